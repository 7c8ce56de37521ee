find_package(Ceres REQUIRED)

# Target carf_evaluation (carf::evaluation): "carf_eval" is the executable.
carf_add_library(NAME evaluation
  SOURCES src/mask_metrics.cc src/cross_view.cc src/language_level.cc src/ground_truth.cc src/scores.cc
          src/pose_alignment.cc src/selection_3d.cc src/unseen_queries.cc src/report.cc src/evaluate.cc
  DEPS carf::core carf::colmap carf::masks carf::pairs carf::refer carf::synthscene Ceres::ceres Eigen3::Eigen
       nlohmann_json::nlohmann_json ${OpenCV_LIBS})
