carf_add_library(NAME core
  SOURCES src/app.cc src/files.cc src/fingerprint.cc src/image_io.cc src/log.cc src/progress.cc
          src/thread_pool.cc src/workspace.cc
  DEPS ${OpenCV_LIBS} nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt CLI11::CLI11 Threads::Threads)
