carf_add_test(NAME colmap
  SOURCES camera_models_test.cc colmap_cli_test.cc database_test.cc reconstruction_io_test.cc
          model_converter_test.cc
  DEPS carf::colmap ${OpenCV_LIBS})
