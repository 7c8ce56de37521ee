# Synthetic scenes with exact ground truth (ray tracer, expressions, pseudo masks).
carf_add_library(NAME synthscene
  SOURCES
    src/random.cc
    src/polynomial.cc
    src/primitives.cc
    src/signed_distance.cc
    src/scene_geometry.cc
    src/scene.cc
    src/texture.cc
    src/scene_generator.cc
    src/camera_rig.cc
    src/ray_tracer.cc
    src/expressions.cc
    src/pseudo_masks.cc
    src/synth_scene_writer.cc
  DEPS carf::core carf::colmap Eigen3::Eigen nlohmann_json::nlohmann_json ${OpenCV_LIBS})
