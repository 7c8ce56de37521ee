// Random table-top scenes: object attributes, sizes and non-overlapping
// placement, all drawn from one seed.
#pragma once

#include <cstdint>

#include "carf/synthscene/scene.h"

namespace carf::synth {

struct SceneOptions {
  int num_objects = 7;             // 2..12 objects on the table
  // Probability that a new object repeats an earlier object's shape (with a
  // different colour) or colour (with a different shape): the similar
  // distractors that make referring harder than naming a shape.
  double repeat_shape_probability = 0.35;
  double repeat_colour_probability = 0.3;
  // Minimum gap between object footprints (metres).
  double min_gap = 0.035;

  void Check() const;  // throws InputError
};

// The scene for (seed, attempt); the writer retries with attempt + 1 when a
// scene cannot be described unambiguously.
Scene GenerateScene(const SceneOptions& options, uint64_t seed, int attempt = 0);

}  // namespace carf::synth
