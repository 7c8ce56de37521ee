carf_add_test(NAME eval SOURCES metrics_test.cc ground_truth_test.cc pose_alignment_test.cc report_test.cc
              DEPS carf::evaluation ${OpenCV_LIBS})
