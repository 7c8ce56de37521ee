carf_add_app(NAME carf_batch SOURCES main.cc DEPS carf::pipelines CLI11::CLI11)
