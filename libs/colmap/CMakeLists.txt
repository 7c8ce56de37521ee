carf_add_library(NAME colmap
  SOURCES src/camera.cc src/camera_models.cc src/colmap_cli.cc src/colmap_import.cc
          src/database.cc src/reconstruction.cc src/reconstruction_io.cc
          src/reconstruction_io_binary.cc src/sfm_stage.cc
  DEPS carf::core Eigen3::Eigen SQLite::SQLite3)
