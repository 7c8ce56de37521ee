carf_add_library(NAME core
  SOURCES src/app.cc src/device.cc src/files.cc src/fingerprint.cc src/image_io.cc src/image_write.cc src/kill_point.cc src/log.cc
          src/progress.cc src/thread_pool.cc src/workspace.cc src/test_split.cc src/stage.cc src/stage_check.cc src/training_loop.cc
  CUDA_SOURCES src/cuda_device.cu src/cuda_errors.cc
  DEPS ${OpenCV_LIBS} nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt CLI11::CLI11 Threads::Threads)
if(CARF_CUDA_ENABLED)
  target_link_libraries(carf_core PUBLIC ${CARF_CUDART})
endif()
