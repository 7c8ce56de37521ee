carf_add_test(NAME gs_train
  SOURCES image_loss_test.cc densify_test.cc trainer_test.cc pretrain_stage_test.cc
  DEPS carf::gs_train ${OpenCV_LIBS})
add_dependencies(test_gs_train carf_pretrain)

# Bit-for-bit resume checks with a pinned pool size (see resume_test.cc):
# one thread, and again with two.
carf_add_test(NAME gs_train_resume SOURCES resume_test.cc DEPS carf::gs_train ${OpenCV_LIBS})
add_test(NAME gs_train_resume_2threads COMMAND test_gs_train_resume)
get_test_property(gs_train_resume ENVIRONMENT resume_env)
set_tests_properties(gs_train_resume_2threads PROPERTIES TIMEOUT 300 ENVIRONMENT "${resume_env};CARF_RESUME_TEST_THREADS=2")

# Pretraining on the GPU against the CPU; skips without a device (label gpu).
carf_add_test(NAME cuda_pretrain SOURCES cuda_pretrain_test.cc DEPS carf::gs_train ${OpenCV_LIBS} LABELS gpu)
target_include_directories(test_cuda_pretrain PRIVATE ${CMAKE_SOURCE_DIR}/libs/gs_train/src)
