// What both ways of making a field (the trained field, the lift) read from a
// workspace, checked once (train_stage.cc), and what their field/config.json
// share. Internal to the train stage.
#pragma once

#include <memory>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/core/test_split.h"
#include "carf/core/workspace.h"
#include "carf/refer/train_stage.h"
#include "carf/refer/training_data.h"
#include "carf/text/text_encoder.h"

namespace carf::refer {

struct TrainInputs {
  Workspace ws;
  std::unique_ptr<text::TextEncoder> encoder;
  TestSplit split;
  TrainingData data;
  nlohmann::json inputs;  // fingerprints a rerun is compared against
};

// InputError naming the missing file and the stage that makes it; writes
// nothing but the split record (--test-views) and text-cache entries.
TrainInputs LoadTrainInputs(const TrainStageOptions& options, bool need_pairs);

// config.json's text model, queries (those of data.set.queries at `queries`),
// split and inputs.
nlohmann::json BaseFieldInfo(const TrainInputs& in, const std::vector<size_t>& queries);

// The weight cache's budget: cache_mb MiB, or (< 0) a quarter of physical memory.
size_t CacheBudgetBytes(double cache_mb);

// carf_train --method lift (lift_stage.cc).
TrainStageResult RunLiftStage(const TrainStageOptions& options);

}  // namespace carf::refer
