carf_add_test(NAME fitting SOURCES adam_test.cc DEPS carf::fitting)
