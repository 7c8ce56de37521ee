carf_add_app(NAME carf_serve SOURCES main.cc DEPS carf::serving CLI11::CLI11)
