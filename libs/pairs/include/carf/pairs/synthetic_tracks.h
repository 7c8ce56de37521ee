// Synthetic tracks that look like a video or walk-around capture: images lie
// along a closed trajectory and a point is tracked over a run of nearby
// images (2..10 of them, consecutive but for occasional missed frames); a
// small fraction of tracks also reappears where the trajectory passes the
// same place again (half a loop later). Points are generated in random order
// of their first image, as a worst case for memory locality. Used by the
// tests and by the benchmark.
#pragma once

#include <cstdint>

#include "carf/colmap/reconstruction.h"
#include "carf/pairs/covisibility_index.h"

namespace carf::pairs {

struct SyntheticTrackOptions {
  uint32_t num_images = 10000;
  uint64_t num_points = 2000000;
  int min_track_length = 2;   // inclusive
  int max_track_length = 10;  // inclusive
  // Probability of skipping a frame between two consecutive track members.
  double skip_probability = 0.15;
  // Fraction of tracks whose second half lies half a loop away (revisits).
  double revisit_fraction = 0.02;
  // Fraction of observations that are duplicates (same image twice in one
  // track), to exercise dedup.
  double duplicate_fraction = 0.0;
  uint64_t seed = 1;
};

TrackTable MakeSyntheticTracks(const SyntheticTrackOptions& options);

// A consistent COLMAP model with these tracks: one PINHOLE camera, image ids
// 1..num_views named "img_000001.jpg", points with ids 1..num_points, and a
// 2D point per observation.
colmap::Reconstruction MakeReconstructionFromTracks(const TrackTable& tracks);

}  // namespace carf::pairs
