carf_add_test(NAME serve SOURCES serve_test.cc DEPS carf::serving ${OpenCV_LIBS} TIMEOUT 600)
target_compile_definitions(test_serve PRIVATE CARF_TEXT_TEST_DIR="${CMAKE_SOURCE_DIR}/tests/text")
add_dependencies(test_serve carf_serve)
