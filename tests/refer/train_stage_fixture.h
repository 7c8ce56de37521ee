// The train stage tests' fixture: a small synthetic workspace, a short run
// of the stage, and the test-view IoU of a text's answer.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include "carf/masks/mask_image.h"
#include "carf/refer/query.h"
#include "carf/refer/train_stage.h"
#include "testing/test_util.h"
#include "workspace_scene.h"

namespace carf::refer {

namespace fs = std::filesystem;
using carf::testing::TempDir;

inline TrainStageOptions SmallRun(const testing::SceneWorkspace& s, int64_t steps) {
  TrainStageOptions o;
  o.workspace = s.ws;
  o.text_model_dir = s.text_model;
  o.train.steps = steps;
  o.train.tau_every = 100;
  o.checkpoint_every = 0;
  return o;
}

inline double TestViewIoU(const testing::SceneWorkspace& s, const std::string& text, const std::string& object) {
  QueryOptions q;
  q.workspace = s.ws;
  q.texts = {text};
  q.text_model_dir = s.text_model;
  q.write_images = false;
  q.keep_masks = true;
  const QueryResult r = RunQuery(q);  // the test views: view_00 and view_08
  EXPECT_EQ(r.rows.size(), 2u);
  double sum = 0;
  for (const QueryViewResult& row : r.rows) {
    const size_t v = static_cast<size_t>(std::find(s.view_names.begin(), s.view_names.end(), row.view) - s.view_names.begin());
    sum += masks::MaskIoU(row.mask, s.truth.at(object)[v]);
  }
  return sum / static_cast<double>(r.rows.size());
}

class TrainStageTest : public ::testing::Test {
 protected:
  void SetUp() override { scene_ = testing::MakeSceneWorkspace(dir_.path()); }
  TempDir dir_;
  testing::SceneWorkspace scene_;
};

}  // namespace carf::refer
