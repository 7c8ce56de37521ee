carf_add_test(NAME synthscene
  SOURCES
    polynomial_test.cc
    primitives_test.cc
    expressions_test.cc
    carf_synth_app_test.cc
  DEPS carf::synthscene carf::colmap carf::core)
