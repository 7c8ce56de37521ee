carf_add_test(NAME core
  SOURCES device_test.cc files_test.cc fingerprint_test.cc image_io_test.cc progress_test.cc thread_pool_test.cc
          workspace_test.cc test_split_test.cc training_loop_test.cc stage_test.cc
  DEPS carf::core)
