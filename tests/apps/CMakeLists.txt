# End-to-end tests of the executables (they run the binaries in bin/).
carf_add_test(NAME carf_sfm_cli SOURCES carf_sfm_cli_test.cc DEPS carf::colmap ${OpenCV_LIBS} TIMEOUT 300)
carf_add_test(NAME carf_sfm_real SOURCES carf_sfm_real_test.cc DEPS carf::colmap carf::evaluation ${OpenCV_LIBS}
              LABELS integration TIMEOUT 1200
              CASES sceaux=SceauxCastle.* temple=TempleRing.* lund=LundStreet.* sample=SampleScene.*)
add_dependencies(test_carf_sfm_real carf_eval)  # the temple case checks the poses through carf_eval
