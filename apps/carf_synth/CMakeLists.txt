carf_add_app(NAME carf_synth SOURCES main.cc DEPS carf::synthscene carf::core CLI11::CLI11)
