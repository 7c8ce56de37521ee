carf_add_test(NAME refer SOURCES objective_test.cc lift_test.cc object_traits_test.cc DEPS carf::refer carf::refer_model)
carf_add_test(NAME refer_stage SOURCES train_stage_test.cc query_stage_test.cc cli_test.cc DEPS carf::refer ${OpenCV_LIBS} TIMEOUT 600)
target_compile_definitions(test_refer_stage PRIVATE CARF_TEXT_TEST_DIR="${CMAKE_SOURCE_DIR}/tests/text")
add_dependencies(test_refer_stage carf_train carf_query)
# The field's step on the GPU against the CPU; skips without a device (label gpu).
carf_add_test(NAME cuda_field SOURCES cuda_field_test.cc DEPS carf::refer_model LABELS gpu)
carf_add_test(NAME cuda_trainer SOURCES cuda_trainer_test.cc DEPS carf::refer_model LABELS gpu)
