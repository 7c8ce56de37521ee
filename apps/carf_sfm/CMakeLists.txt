carf_add_app(NAME carf_sfm SOURCES main.cc DEPS carf::colmap)
