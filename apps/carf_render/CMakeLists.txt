carf_add_app(NAME carf_render SOURCES main.cc render_views.cc DEPS carf::splat carf::colmap ${OpenCV_LIBS} CLI11::CLI11)
