carf_add_app(NAME carf_pretrain SOURCES main.cc DEPS carf::recon CLI11::CLI11)
