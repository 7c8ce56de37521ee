// The objects' solids read back from a carf_synth ground_truth/scene.json
// (written by synth_scene_writer.cc; docs/synth.md): what carf_eval needs to
// say which reconstructed Gaussians belong to which object in 3D.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/synthscene/primitives.h"

namespace carf::synth {

struct SceneShape {
  std::string id;  // "obj00", ...: the object column of queries.txt
  int label = 0;   // its value in ground_truth/instances/
  Primitive shape;
};

// InputError naming the file and the entry when the file is not a
// carf-synth-scene or an object's shape, base, yaw or dims are missing or bad.
std::vector<SceneShape> ReadSceneShapes(const std::filesystem::path& scene_json);

}  // namespace carf::synth
