carf_add_app(NAME carf_pretrain SOURCES main.cc DEPS carf::gs_train CLI11::CLI11)
