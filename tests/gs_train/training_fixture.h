// Training helpers shared by the trainer tests.
#pragma once

#include <gtest/gtest.h>

#include "carf/gs_train/init_gaussians.h"
#include "carf/gs_train/trainer.h"
#include "synthetic_scene.h"

namespace carf::gs_train::testing {

// A short schedule that exercises every mechanism within a few dozen steps.
inline TrainOptions ShortSchedule(int64_t steps) {
  TrainOptions o;
  o.steps = steps;
  o.lr.position_decay_steps = steps;
  o.sh_degree_interval = 15;
  o.densify_from = 5;
  o.densify_until = steps;
  o.densify_interval = 10;
  o.opacity_reset_interval = 25;
  o.densify.grad_threshold = 1e-5;  // tiny scene: make sure clones and splits happen
  o.densify.max_gaussians = 2000;
  return o;
}

inline splat::GaussianSet InitFromModel(const SyntheticScene& s) {
  std::vector<float> xyz, rgb;
  for (const auto& [id, p] : s.model.points3D) {
    for (int a = 0; a < 3; ++a) {
      xyz.push_back(static_cast<float>(p.xyz[a]));
      rgb.push_back(p.rgb[a] / 255.0f);
    }
  }
  return GaussiansFromPoints(xyz, rgb, InitOptions{});
}

inline void Train(const TrainOptions& o, const SyntheticScene& s, int64_t until, TrainerState* state) {
  TrainScratch scratch;
  // View 0 is held out.
  while (state->step < until) {
    const size_t v = 1 + NextTrainView(s.cameras.size() - 1, state);
    TrainStep(o, 3.85, s.cameras[v], s.images[v], state, &scratch);
  }
}

inline void ExpectSameState(const TrainerState& a, const TrainerState& b) {
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.gaussians.sh_degree, b.gaussians.sh_degree);
  EXPECT_EQ(a.gaussians.means, b.gaussians.means);
  EXPECT_EQ(a.gaussians.log_scales, b.gaussians.log_scales);
  EXPECT_EQ(a.gaussians.rotations, b.gaussians.rotations);
  EXPECT_EQ(a.gaussians.logit_opacities, b.gaussians.logit_opacities);
  EXPECT_EQ(a.gaussians.sh, b.gaussians.sh);
  for (int k = 0; k < kNumParamGroups; ++k) {
    EXPECT_EQ(a.adam.groups[k].m, b.adam.groups[k].m);
    EXPECT_EQ(a.adam.groups[k].v, b.adam.groups[k].v);
    EXPECT_EQ(a.adam.groups[k].step, b.adam.groups[k].step);
  }
  EXPECT_EQ(a.stats.grad_accum, b.stats.grad_accum);
  EXPECT_EQ(a.stats.denom, b.stats.denom);
  EXPECT_EQ(a.view_order, b.view_order);
  EXPECT_EQ(a.view_cursor, b.view_cursor);
}

}  // namespace carf::gs_train::testing
