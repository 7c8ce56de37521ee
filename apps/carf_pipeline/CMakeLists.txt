carf_add_app(NAME carf_pipeline SOURCES main.cc DEPS carf::pipelines CLI11::CLI11)
