carf_add_test(NAME recon
  SOURCES adam_test.cc image_loss_test.cc densify_test.cc trainer_test.cc pretrain_stage_test.cc
  DEPS carf::recon ${OpenCV_LIBS})
add_dependencies(test_recon carf_pretrain)

# Bit-for-bit resume checks run with a one-thread pool (see resume_test.cc).
carf_add_test(NAME recon_resume SOURCES resume_test.cc DEPS carf::recon ${OpenCV_LIBS})
