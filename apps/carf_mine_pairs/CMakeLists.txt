carf_add_app(NAME carf_mine_pairs SOURCES main.cc DEPS carf::pairs CLI11::CLI11)
