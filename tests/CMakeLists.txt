# tests/<lib>/ mirrors libs/<lib>/; tests/apps/ holds end-to-end tests of the executables.
file(GLOB carf_app_dirs RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT carf_app_dirs)
foreach(dir ${carf_app_dirs})
  if(NOT dir IN_LIST CARF_EXCLUDE AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
