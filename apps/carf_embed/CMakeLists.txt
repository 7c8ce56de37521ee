carf_add_app(NAME carf_embed SOURCES main.cc DEPS carf::text)
