carf_add_library(NAME refer
  SOURCES src/tensor.cc src/field_config.cc src/field_params.cc src/layers.cc src/field_model.cc
          src/objective.cc
  DEPS carf::core carf::splat carf::recon carf::masks carf::pairs carf::text Eigen3::Eigen
       nlohmann_json::nlohmann_json)
