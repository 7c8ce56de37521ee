carf_add_app(NAME carf_import_masks SOURCES main.cc DEPS carf::masks CLI11::CLI11)
