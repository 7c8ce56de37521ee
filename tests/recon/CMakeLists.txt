carf_add_test(NAME recon
  SOURCES adam_test.cc image_loss_test.cc densify_test.cc trainer_test.cc pretrain_stage_test.cc
  DEPS carf::recon ${OpenCV_LIBS})
add_dependencies(test_recon carf_pretrain)

# Bit-for-bit resume checks with a pinned pool size (see resume_test.cc):
# one thread, and again with two.
carf_add_test(NAME recon_resume SOURCES resume_test.cc DEPS carf::recon ${OpenCV_LIBS})
add_test(NAME recon_resume_2threads COMMAND test_recon_resume)
get_test_property(recon_resume ENVIRONMENT resume_env)
set_tests_properties(recon_resume_2threads PROPERTIES TIMEOUT 300 ENVIRONMENT "${resume_env};CARF_RESUME_TEST_THREADS=2")

# Pretraining on the GPU against the CPU; skips without a device (label gpu).
carf_add_test(NAME cuda_pretrain SOURCES cuda_pretrain_test.cc DEPS carf::recon ${OpenCV_LIBS} LABELS gpu)
target_include_directories(test_cuda_pretrain PRIVATE ${CMAKE_SOURCE_DIR}/libs/recon/src)
