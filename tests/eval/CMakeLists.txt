carf_add_test(NAME eval SOURCES metrics_test.cc ground_truth_test.cc pose_alignment_test.cc report_test.cc
              DEPS carf::evaluation ${OpenCV_LIBS})
carf_add_test(NAME eval_stage SOURCES eval_stage_test.cc DEPS carf::evaluation ${OpenCV_LIBS} TIMEOUT 600)
target_compile_definitions(test_eval_stage PRIVATE CARF_TEXT_TEST_DIR="${CMAKE_SOURCE_DIR}/tests/text")
add_dependencies(test_eval_stage carf_eval)
