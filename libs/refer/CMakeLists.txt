carf_add_library(NAME refer
  SOURCES src/tensor.cc src/field_config.cc src/field_params.cc src/layers.cc src/field_model.cc
          src/interaction.cc src/attention_keys.cc src/objective.cc src/camera_descriptor.cc src/train_options.cc src/trainer.cc src/view_renderer.cc
          src/field_io.cc src/training_data.cc src/train_stage.cc src/field_predictor.cc src/query_images.cc src/query_views.cc src/query.cc
  DEPS carf::core carf::colmap carf::splat carf::recon carf::masks carf::pairs carf::text Eigen3::Eigen
       nlohmann_json::nlohmann_json ${OpenCV_LIBS})
