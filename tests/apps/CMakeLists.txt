# End-to-end tests of the executables (they run the binaries in bin/).
carf_add_test(NAME carf_sfm_cli SOURCES carf_sfm_cli_test.cc DEPS carf::colmap ${OpenCV_LIBS} TIMEOUT 300)
carf_add_test(NAME carf_sfm_real SOURCES carf_sfm_real_test.cc DEPS carf::colmap carf::evaluation ${OpenCV_LIBS}
              LABELS integration TIMEOUT 1200
              CASES sceaux=SceauxCastle.* temple=TempleRing.* lund=LundStreet.* sample=SampleScene.*)
add_dependencies(test_carf_sfm_real carf_eval)  # the temple case checks the poses through carf_eval
# Every flag an error message suggests exists in the executable it names (scripts/check_flag_messages.py).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME flag_messages COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/scripts/check_flag_messages.py
           ${CMAKE_BINARY_DIR}/bin ${CMAKE_SOURCE_DIR})
  set_tests_properties(flag_messages PROPERTIES TIMEOUT 120)
endif()
