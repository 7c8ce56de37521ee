// Procedural textures (linear-RGB albedo) for the synthetic scenes.
//
// The room must be rich in non-repeating detail at several scales, because
// the sample scene is reconstructed from pixels by COLMAP's SIFT: the table
// top is terrazzo (chips of random size and colour over a mottled base), the
// floor is planks with per-plank tone and grain, the walls are mottled
// plaster with scattered prints. Objects carry the pattern their attributes
// name (plain, striped, checkered, dotted) with a faint mottling.
//
// All functions are pure: the same seed and point give the same value on
// every platform (integer lattice hashes, no std:: distributions).
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "carf/synthscene/scene.h"

namespace carf::synth {

// Value noise in [0, 1] with quintic interpolation between lattice points.
double ValueNoise(uint64_t seed, const Eigen::Vector3d& p);
// Fractal sum of `octaves` value-noise layers (each twice the frequency and
// half the amplitude of the last), normalised to [0, 1].
double Fbm(uint64_t seed, const Eigen::Vector3d& p, int octaves);

// Surface albedos; points are in world metres unless noted.
Eigen::Vector3d TableTopAlbedo(uint64_t seed, const Eigen::Vector2d& xy);
Eigen::Vector3d TableSideAlbedo(uint64_t seed, const Eigen::Vector3d& p);
Eigen::Vector3d FloorAlbedo(uint64_t seed, const Eigen::Vector2d& xy);
// face: 1 ceiling, 2..5 walls (see IntersectRoomInterior); p on that face.
Eigen::Vector3d WallAlbedo(uint64_t seed, int face, const Eigen::Vector3d& p);
// The object's pattern at a point of its local frame.
Eigen::Vector3d ObjectAlbedo(uint64_t seed, const SceneObject& object, const Eigen::Vector3d& p_local);

}  // namespace carf::synth
