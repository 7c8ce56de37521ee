carf_add_test(NAME splat
  SOURCES ply_io_test.cc math_test.cc forward_test.cc backward_test.cc edge_cases_test.cc frozen_geometry_test.cc
  DEPS carf::splat ${OpenCV_LIBS})
target_include_directories(test_splat PRIVATE ${CMAKE_SOURCE_DIR}/libs/splat/src)
carf_add_test(NAME carf_render_cli SOURCES carf_render_cli_test.cc DEPS carf::splat ${OpenCV_LIBS})
target_include_directories(test_splat PRIVATE ${CMAKE_SOURCE_DIR}/libs/splat/src)
add_dependencies(test_carf_render_cli carf_render)
# CUDA against CPU; skips without a device (scripts/gpu_check.sh runs label gpu).
carf_add_test(NAME cuda_parity SOURCES cuda_parity_test.cc DEPS carf::splat LABELS gpu)
