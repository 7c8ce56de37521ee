carf_add_app(NAME carf_eval SOURCES main.cc DEPS carf::evaluation CLI11::CLI11)
