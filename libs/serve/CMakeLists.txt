# carf_serve's library: the scene service, the orbit camera, the HTTP routes
# and the page (docs/serve.md). cpp-httplib is linked here only.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# The page, embedded as a string (regenerated when page.html changes).
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/src/page.html CARF_PAGE_HTML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS src/page.html)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/page_html.cc
     CONTENT "// Generated from libs/serve/src/page.html by CMake.\n#include \"carf/serve/http_server.h\"\n\nnamespace carf::serve {\n\nconst std::string& PageHtml() {\n  static const std::string page = R\"CARFPAGE(@CARF_PAGE_HTML@)CARFPAGE\";\n  return page;\n}\n\n}  // namespace carf::serve\n"
     @ONLY)

# Target carf_serving (carf::serving): "carf_serve" is the executable.
carf_add_library(NAME serving
  SOURCES src/orbit_rig.cc src/scene_service.cc src/http_server.cc ${CMAKE_CURRENT_BINARY_DIR}/page_html.cc
  DEPS carf::refer carf::evaluation carf::masks carf::splat carf::core PkgConfig::CPP_HTTPLIB Eigen3::Eigen
       nlohmann_json::nlohmann_json ${OpenCV_LIBS})
