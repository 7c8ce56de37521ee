# Fuzz targets of the parsers of user files (fuzz_target.h). In every build:
# test_fuzz_replay (the corpora and crash regressions, an ordinary ctest test)
# and fuzz_make_seeds. With CARF_FUZZ=ON (clang; scripts/fuzz.sh): one
# libFuzzer executable fuzz_<target> per target.
file(GLOB carf_fuzz_target_sources ${CMAKE_CURRENT_SOURCE_DIR}/targets/*.cc)
add_library(carf_fuzz_targets OBJECT fuzz_support.cc seed_models.cc ${carf_fuzz_target_sources})
target_include_directories(carf_fuzz_targets PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/tests)
target_link_libraries(carf_fuzz_targets PUBLIC carf::colmap carf::core carf::masks carf::pairs carf::gs_train
                      carf::refer carf::splat carf::text carf::pipelines ${OpenCV_LIBS} GTest::gtest)
target_compile_definitions(carf_fuzz_targets PRIVATE CARF_TEXT_TEST_DIR="${CMAKE_SOURCE_DIR}/tests/text")
target_compile_options(carf_fuzz_targets PRIVATE ${CARF_WARNINGS})

add_executable(fuzz_make_seeds make_seeds.cc)
target_link_libraries(fuzz_make_seeds PRIVATE carf_fuzz_targets)

carf_add_test(NAME fuzz_replay SOURCES replay_test.cc DEPS carf_fuzz_targets TIMEOUT 300)
target_compile_definitions(test_fuzz_replay PRIVATE CARF_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

if(CARF_FUZZ)
  set(carf_fuzz_names "")
  foreach(src ${carf_fuzz_target_sources})
    file(STRINGS ${src} lines REGEX "^CARF_FUZZ_TARGET\\(")
    foreach(line ${lines})
      string(REGEX REPLACE "^CARF_FUZZ_TARGET\\(([A-Za-z0-9_]+)\\).*" "\\1" name "${line}")
      list(APPEND carf_fuzz_names ${name})
    endforeach()
  endforeach()
  foreach(name ${carf_fuzz_names})
    add_executable(fuzz_${name} libfuzzer_main.cc)
    target_compile_definitions(fuzz_${name} PRIVATE CARF_FUZZ_TARGET_NAME="${name}")
    target_link_libraries(fuzz_${name} PRIVATE carf_fuzz_targets)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
  list(TRANSFORM carf_fuzz_names PREPEND fuzz_ OUTPUT_VARIABLE carf_fuzz_executables)
  add_custom_target(fuzz_targets DEPENDS ${carf_fuzz_executables} fuzz_make_seeds)
  file(WRITE ${CMAKE_BINARY_DIR}/fuzz_targets.txt "${carf_fuzz_names}")
endif()
