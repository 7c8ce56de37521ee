# Helpers used by every library, app and test so that flags stay uniform.

set(CARF_WARNINGS -Wall -Wextra)

# carf_add_library(NAME <name> SOURCES ... [CUDA_SOURCES ...] [DEPS ...])
#   Creates target carf_<name> (alias carf::<name>) with include/ as its
#   public include directory.
function(carf_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;CUDA_SOURCES;DEPS" ${ARGN})
  set(target carf_${ARG_NAME})
  set(sources ${ARG_SOURCES})
  if(CARF_CUDA_ENABLED)
    list(APPEND sources ${ARG_CUDA_SOURCES})
  endif()
  if(CARF_CUDA_EMULATION)
    # .cu files compiled by the C++ compiler, as C++.
    foreach(src ${ARG_CUDA_SOURCES})
      if(src MATCHES "\\.cu$")
        set_source_files_properties(${src} PROPERTIES LANGUAGE CXX COMPILE_OPTIONS "-x;c++")
      endif()
    endforeach()
  endif()
  add_library(${target} STATIC ${sources})
  add_library(carf::${ARG_NAME} ALIAS ${target})
  target_include_directories(${target} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                        PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(${target} PUBLIC ${ARG_DEPS})
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${CARF_WARNINGS}>)
  if(CARF_CUDA_ENABLED)
    target_compile_definitions(${target} PUBLIC CARF_WITH_CUDA=1)
  endif()
endfunction()

# carf_add_app(NAME <name> SOURCES ... DEPS ...): an executable in bin/.
function(carf_add_app)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;DEPS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_DEPS})
  target_compile_options(${ARG_NAME} PRIVATE ${CARF_WARNINGS})
endfunction()

# carf_add_test(NAME <name> SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s]
#               [CASES suffix=GtestFilter ...])
#   One GoogleTest executable test_<name>, registered as one ctest entry, or,
#   with CASES, as one entry <name>_<suffix> per gtest filter (long suites get
#   their own timeouts and progress lines). Tests read CARF_BIN_DIR /
#   CARF_SOURCE_DIR / CARF_DEFAULT_SHARED_DATA from the environment.
function(carf_add_test)
  cmake_parse_arguments(ARG "" "NAME;TIMEOUT" "SOURCES;DEPS;LABELS;CASES" ${ARGN})
  set(target test_${ARG_NAME})
  add_executable(${target} ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_options(${target} PRIVATE ${CARF_WARNINGS})
  target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  get_filename_component(shared_data ${CMAKE_SOURCE_DIR}/../shared/data ABSOLUTE)
  set(names "")
  if(ARG_CASES)
    foreach(case ${ARG_CASES})
      string(REPLACE "=" ";" parts "${case}")
      list(GET parts 0 suffix)
      list(GET parts 1 filter)
      add_test(NAME ${ARG_NAME}_${suffix} COMMAND ${target} --gtest_filter=${filter})
      list(APPEND names ${ARG_NAME}_${suffix})
    endforeach()
  else()
    add_test(NAME ${ARG_NAME} COMMAND ${target})
    set(names ${ARG_NAME})
  endif()
  foreach(name ${names})
    set_tests_properties(${name} PROPERTIES
      TIMEOUT ${ARG_TIMEOUT}
      ENVIRONMENT "CARF_BIN_DIR=${CMAKE_BINARY_DIR}/bin;CARF_SOURCE_DIR=${CMAKE_SOURCE_DIR};CARF_DEFAULT_SHARED_DATA=${shared_data}")
    if(ARG_LABELS)
      set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}")
    endif()
  endforeach()
endfunction()
