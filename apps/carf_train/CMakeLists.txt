carf_add_app(NAME carf_train SOURCES main.cc DEPS carf::refer CLI11::CLI11)
