carf_add_app(NAME carf_query SOURCES main.cc DEPS carf::refer CLI11::CLI11)
