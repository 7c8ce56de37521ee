carf_add_test(NAME refer SOURCES objective_test.cc DEPS carf::refer)
