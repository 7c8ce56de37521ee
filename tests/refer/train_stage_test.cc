// The train stage end to end on a small synthetic workspace: training drives
// the test-view IoU up, resume and seeds are bit-exact (also with the votes
// and the moving average), held-out queries are not trained, and bad input
// fails cleanly.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <iostream>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/stage_check.h"
#include "carf/core/workspace.h"
#include "carf/masks/mask_image.h"
#include "carf/masks/mask_io.h"
#include "carf/refer/field_io.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/lift_guard.h"
#include "carf/refer/query.h"
#include "carf/refer/train_stage.h"
#include "carf/refer/training_data.h"
#include "carf/refer/view_renderer.h"
#include "carf/splat/ply_io.h"
#include "testing/test_util.h"
#include "train_stage_fixture.h"

namespace carf::refer {
namespace {

// --lr-final: a cosine from the full rate at step 1 to the fraction at the last step.
// A checkpoint's record: a resume must match its flags and inputs; what
// else it notes (the arithmetic: the CPU's thread count, or the GPU) is not
// compared, so a CPU run resumes on the GPU and back.
TEST(TrainCheckpointTest, ResumeMatchesFlagsAndInputsOnly) {
  TempDir dir;
  const fs::path path = dir.path() / "state.bin";
  const FieldLayout layout = FieldLayout::Build(FieldConfig(), 3);
  const TrainerState state = InitialTrainerState(layout, 2);
  const nlohmann::json match = {{"flags", {{"steps", 10}}}, {"inputs", {{"gaussians", "a"}}}};
  nlohmann::json record = match;
  record["arithmetic"] = "cuda";
  WriteTrainerCheckpoint(path, state, record);
  nlohmann::json stored;
  const TrainerState back = ReadTrainerCheckpoint(path, match, layout.params.total(), &stored);
  EXPECT_EQ(stored, record);
  EXPECT_EQ(back.params.size(), state.params.size());
  EXPECT_TRUE(std::equal(back.params.begin(), back.params.end(), state.params.begin()));
  nlohmann::json other = match;
  other["inputs"]["gaussians"] = "b";
  try {
    ReadTrainerCheckpoint(path, other, layout.params.total());
    ADD_FAILURE() << "a checkpoint of other inputs was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("another inputs"), std::string::npos) << e.what();
  }
}

TEST(TrainOptionsTest, LearningRateFollowsACosineToTheFinalFraction) {
  TrainOptions o;
  o.steps = 101;
  EXPECT_EQ(o.LrScaleAt(1), 1.0);  // the default is constant
  EXPECT_EQ(o.LrScaleAt(101), 1.0);
  o.lr_final = 0.1;
  EXPECT_DOUBLE_EQ(o.LrScaleAt(1), 1.0);
  EXPECT_NEAR(o.LrScaleAt(51), 0.55, 1e-12);  // halfway: the mean of both ends
  EXPECT_DOUBLE_EQ(o.LrScaleAt(101), 0.1);
  for (int64_t s = 2; s <= 101; ++s) EXPECT_LT(o.LrScaleAt(s), o.LrScaleAt(s - 1)) << s;
  EXPECT_DOUBLE_EQ(o.LrScaleAt(500), 0.1);  // past the end (a resumed run whose --steps shrank)
  o.lr_final = 0;
  EXPECT_THROW(o.Check(), InputError);
}

TEST_F(TrainStageTest, TrainingSegmentsTheQueriedObjectOnTestViews) {
  TrainStageOptions o = SmallRun(scene_, 300);
  o.train.lr_field = 1e-2;  // the quick preset's rate
  // The quick preset's start from the lifted votes (the paper's cold start
  // reached a table IoU from 0.48 to above 0.7 with the machine's rounding).
  o.train.features_from_votes = true;
  o.train.pool_votes = true;
  o.train.lambda_con = 0.1;
  const TrainStageResult r = RunTrainStage(o);
  EXPECT_EQ(r.final_step, 300);
  EXPECT_EQ(r.num_trained_queries, 5u);
  EXPECT_EQ(r.num_test_views, 2u);
  EXPECT_EQ(r.cached_views, 14u);
  EXPECT_TRUE(fs::is_regular_file(scene_.ws / "field/field.safetensors"));
  EXPECT_TRUE(fs::is_regular_file(scene_.ws / "field/log.csv"));
  EXPECT_TRUE(fs::is_regular_file(scene_.ws / "field/checkpoint/state.bin"));
  const double chair = TestViewIoU(scene_, "the red chair", "chair");
  const double table = TestViewIoU(scene_, "the wooden table", "table");
  std::cout << "test-view IoU: chair " << chair << ", table " << table << "\n";
  EXPECT_GT(chair, 0.7);
  EXPECT_GT(table, 0.7);

  // Text never seen in training still renders (embedded on the fly), under a new id.
  QueryOptions q;
  q.workspace = scene_.ws;
  q.texts = {"the small red chair near the window"};
  q.text_model_dir = scene_.text_model;
  q.views = {"view_03"};
  q.out_dir = dir_ / "renders";
  q.export_ply = dir_ / "chair.ply";
  const QueryResult unseen = RunQuery(q);
  ASSERT_EQ(unseen.rows.size(), 1u);
  EXPECT_EQ(unseen.rows[0].query_id, "t000");
  EXPECT_TRUE(fs::is_regular_file(dir_ / "renders/t000/view_03_mask.png"));
  EXPECT_TRUE(fs::is_regular_file(dir_ / "renders/t000/view_03_overlay.png"));

  // The exported Gaussians reload as a PLY, hold most of the chair's own
  // Gaussians, and those a test view sees project inside the query's mask there.
  q.texts = {"the red chair"};
  q.views = {"view_00"};
  q.export_ply = dir_ / "chair.ply";
  q.keep_masks = true;
  const QueryResult chair_query = RunQuery(q);
  const masks::MaskImage& predicted = chair_query.rows.at(0).mask;
  const splat::GaussianSet chair_set = splat::ReadGaussiansPly(dir_ / "chair.ply");
  size_t recalled = 0, chair_total = 0;
  for (size_t j = 0; j < scene_.gaussians.size(); ++j) {
    if (scene_.object_of[j] != 0) continue;
    ++chair_total;
    for (size_t i = 0; i < chair_set.size(); ++i) {
      if (chair_set.means[i * 3] == scene_.gaussians.means[j * 3] &&
          chair_set.means[i * 3 + 1] == scene_.gaussians.means[j * 3 + 1] &&
          chair_set.means[i * 3 + 2] == scene_.gaussians.means[j * 3 + 2]) {
        ++recalled;
        break;
      }
    }
  }
  // The lift of the field's own training-view masks (FieldPredictor::Selection):
  // recall 0.97-1.0 and precision 1.0 over 1-4 threads (the mean camera's
  // threshold, before it, kept ground Gaussians beside the chair: precision
  // about 0.6, recall 0.68-0.9).
  EXPECT_GT(static_cast<double>(recalled) / chair_total, 0.9) << recalled << " of " << chair_total;
  EXPECT_GT(static_cast<double>(recalled) / chair_set.size(), 0.9) << recalled << " of " << chair_set.size();
  const splat::RasterCamera& cam = scene_.cameras[0];
  int inside = 0, seen = 0;
  for (size_t i = 0; i < chair_set.size(); ++i) {
    double pc[3];
    for (int r0 = 0; r0 < 3; ++r0) {
      pc[r0] = cam.cam_from_world_translation[r0];
      for (int c = 0; c < 3; ++c) pc[r0] += cam.cam_from_world_rotation[r0 * 3 + c] * chair_set.means[i * 3 + c];
    }
    const int x = static_cast<int>(std::floor(cam.fx * pc[0] / pc[2] + cam.cx));
    const int y = static_cast<int>(std::floor(cam.fy * pc[1] / pc[2] + cam.cy));
    if (pc[2] <= 0 || x < 0 || y < 0 || x >= cam.width || y >= cam.height) continue;
    ++seen;
    inside += predicted.at(x, y) > 0;
  }
  ASSERT_GT(seen, 20);
  EXPECT_GT(static_cast<double>(inside) / seen, 0.5) << inside << " of " << seen;
}

TEST_F(TrainStageTest, ResumeContinuesBitForBit) {
  TrainStageOptions straight = SmallRun(scene_, 40);
  RunTrainStage(straight);
  const AlignedVector<float> want = ReadField(scene_.ws / "field").params;

  std::atomic<bool> stop{false};
  TrainStageOptions first = SmallRun(scene_, 40);
  first.force = true;
  first.stop_requested = &stop;
  first.on_step = [&](const StepReport& r, double) {
    if (r.step == 17) stop = true;
  };
  const TrainStageResult interrupted = RunTrainStage(first);
  EXPECT_TRUE(interrupted.interrupted);
  EXPECT_EQ(interrupted.final_step, 17);
  TrainStageOptions second = SmallRun(scene_, 40);
  second.resume = true;
  const TrainStageResult resumed = RunTrainStage(second);
  EXPECT_EQ(resumed.start_step, 17);
  EXPECT_EQ(resumed.final_step, 40);
  EXPECT_EQ(ReadField(scene_.ws / "field").params, want);
}

// --check (carf_pipeline's plan): the run's own decision, reported, nothing written.
std::string CheckOutcome(TrainStageOptions o) {
  o.check = true;
  return carf::testing::CheckLine([&] { RunTrainStage(o); });
}

TEST_F(TrainStageTest, SameSeedSameFieldAndUpToDateSkips) {
  EXPECT_EQ(CheckOutcome(SmallRun(scene_, 15)), "train: would run: never run");
  EXPECT_FALSE(fs::exists(scene_.ws / "field"));
  RunTrainStage(SmallRun(scene_, 15));
  const AlignedVector<float> a = ReadField(scene_.ws / "field").params;
  EXPECT_EQ(CheckOutcome(SmallRun(scene_, 15)), "train: up to date");
  TrainStageOptions seeded = SmallRun(scene_, 15);
  seeded.train.seed = 5;
  EXPECT_EQ(CheckOutcome(seeded), "train: would run: flags changed: training.seed (0 -> 5)");
  EXPECT_EQ(ReadField(scene_.ws / "field").params, a);
  EXPECT_TRUE(RunTrainStage(SmallRun(scene_, 15)).skipped_up_to_date);
  TrainStageOptions again = SmallRun(scene_, 15);
  again.force = true;
  RunTrainStage(again);
  EXPECT_EQ(ReadField(scene_.ws / "field").params, a);
  TrainStageOptions other = SmallRun(scene_, 15);
  other.train.seed = 5;
  RunTrainStage(other);
  EXPECT_NE(ReadField(scene_.ws / "field").params, a);
}

TEST_F(TrainStageTest, CachedAndRasterisedRendersAgree) {
  const std::vector<splat::RasterCamera> cams(scene_.cameras.begin(), scene_.cameras.begin() + 2);
  ViewRenderer cached(scene_.gaussians, cams), raster(scene_.gaussians, cams);
  EXPECT_EQ(cached.CaptureWeights({0, 1}, size_t{1} << 30), 2u);
  EXPECT_EQ(raster.CaptureWeights({0, 1}, 0), 0u);  // a zero budget caches nothing
  fitting::Rng rng(3);
  std::vector<float> logits(scene_.gaussians.size()), dimage(cams[0].width * cams[0].height);
  for (float& v : logits) v = static_cast<float>(4 * fitting::Uniform01(rng) - 2);
  for (float& v : dimage) v = static_cast<float>(fitting::Uniform01(rng) - 0.5);
  for (int view : {0, 1}) {
    std::vector<float> a, b, da, db;
    cached.Render(view, logits.data(), &a);
    cached.Backward(view, dimage.data(), &da);
    raster.Render(view, logits.data(), &b);
    raster.Backward(view, dimage.data(), &db);
    ASSERT_EQ(a.size(), b.size());
    for (size_t p = 0; p < a.size(); ++p) EXPECT_NEAR(a[p], b[p], 1e-4);
    for (size_t i = 0; i < da.size(); ++i) EXPECT_NEAR(da[i], db[i], 1e-4);
  }
}

TEST_F(TrainStageTest, ANonFiniteLossStopsAndKeepsTheLastGoodState) {
  TrainStageOptions o = SmallRun(scene_, 30);
  o.train.lr_field = 1e30;
  o.train.clip_norm = 0;
  try {
    RunTrainStage(o);
    FAIL() << "expected an error";
  } catch (const InputError&) {
    FAIL() << "a diverged run is not bad input";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("step "), std::string::npos) << what;
    EXPECT_NE(what.find("not finite"), std::string::npos) << what;
  }
  EXPECT_TRUE(fs::is_regular_file(scene_.ws / "field/checkpoint/state.bin"));
  EXPECT_FALSE(fs::exists(scene_.ws / "field/config.json"));
  const Workspace ws = Workspace::Open(scene_.ws, Workspace::Mode::kReadOnly);
  EXPECT_TRUE(ws.manifest()["stages"]["train"].contains("last_failure"));
}

TEST_F(TrainStageTest, MissingInputsAreNamedAndNothingIsWritten) {
  const std::string before = ReadFile(scene_.ws / "workspace.json");
  auto expect_input_error = [&](const std::string& needle) {
    try {
      RunTrainStage(SmallRun(scene_, 5));
      FAIL() << "expected an InputError mentioning " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(scene_.ws / "field"));
    EXPECT_EQ(ReadFile(scene_.ws / "workspace.json"), before);
  };
  fs::rename(scene_.ws / "pairs", dir_ / "pairs");
  expect_input_error("carf_mine_pairs");
  fs::rename(dir_ / "pairs", scene_.ws / "pairs");
  fs::rename(scene_.ws / "gaussians", dir_ / "gaussians");
  expect_input_error("carf_pretrain");
  fs::rename(dir_ / "gaussians", scene_.ws / "gaussians");
  fs::rename(scene_.ws / "queries.json", dir_ / "queries.json");
  expect_input_error("queries");
  fs::rename(dir_ / "queries.json", scene_.ws / "queries.json");
  // Every mask gone: no query is left to train.
  WriteFileAtomic(scene_.ws / "masks/manifest.json", R"({"format": "carf-masks", "version": 1, "masks": []})");
  expect_input_error("no query has a pseudo mask");
}

TEST_F(TrainStageTest, AQueryWithoutMasksIsSkipped) {
  nlohmann::json manifest = nlohmann::json::parse(ReadFile(scene_.ws / "masks/manifest.json"));
  nlohmann::json kept = nlohmann::json::array();
  for (const auto& m : manifest["masks"]) {
    if (m["query"] != "q004") kept.push_back(m);
  }
  manifest["masks"] = kept;
  WriteFileAtomic(scene_.ws / "masks/manifest.json", manifest.dump());
  const TrainStageResult r = RunTrainStage(SmallRun(scene_, 5));
  EXPECT_EQ(r.skipped_queries, std::vector<std::string>{"q004"});
  EXPECT_EQ(r.num_trained_queries, 4u);
}

// No Gaussian visible in any masked view: nothing to lift, exit 2, nothing written.
// --hold-out-queries: the listed queries are not trained (their masks unused,
// so a held-out query's bad masks change nothing), and the field records
// them with their text and object for carf_eval to score as unseen text.
TEST_F(TrainStageTest, HeldOutQueriesAreNotTrainedAndAreRecorded) {
  // q001's masks ruined (all object): pooled with q000's, they would move the chair's votes.
  const nlohmann::json manifest = nlohmann::json::parse(ReadFile(scene_.ws / "masks/manifest.json"));
  for (const auto& m : manifest["masks"]) {
    if (m["query"] == "q001") {
      const masks::MaskImage old = masks::ReadMaskFile(scene_.ws / "masks" / m["file"].get<std::string>()).mask;
      masks::WriteMaskPng(masks::MaskImage(old.width, old.height, 255), scene_.ws / "masks" / m["file"].get<std::string>());
    }
  }
  // The same workspace without q001 at all: the reference.
  const fs::path without = dir_.path() / "without";
  fs::copy(scene_.ws, without, fs::copy_options::recursive);
  nlohmann::json queries = nlohmann::json::parse(ReadFile(without / "queries.json"));
  nlohmann::json kept = nlohmann::json::array();
  for (const auto& q : queries["queries"]) {
    if (q["id"] != "q001") kept.push_back(q);
  }
  queries["queries"] = kept;
  WriteFileAtomic(without / "queries.json", queries.dump());
  nlohmann::json entries = nlohmann::json::array();
  for (const auto& m : manifest["masks"]) {
    if (m["query"] != "q001") entries.push_back(m);
  }
  nlohmann::json reduced = manifest;
  reduced["masks"] = entries;
  WriteFileAtomic(without / "masks/manifest.json", reduced.dump());

  const fs::path held = dir_.path() / "held.txt";
  WriteFileAtomic(held, "# held-out phrasings\nq001\tthe chair left of the table\tchair\n\n  q004\n");
  TrainStageOptions o = SmallRun(scene_, 1);
  o.method = TrainMethod::kLift;
  o.hold_out_file = held;
  const TrainStageResult r = RunTrainStage(o);
  EXPECT_EQ(r.num_queries, 3u);
  const nlohmann::json info = nlohmann::json::parse(ReadFile(scene_.ws / "field/config.json"));
  std::vector<std::string> trained;
  for (const auto& q : info["queries"]) trained.push_back(q["id"]);
  EXPECT_EQ(trained, (std::vector<std::string>{"q000", "q002", "q003"}));
  ASSERT_EQ(info["held_out_queries"].size(), 2u);
  EXPECT_EQ(info["held_out_queries"][0]["id"], "q001");
  EXPECT_EQ(info["held_out_queries"][0]["text"], "the chair left of the table");
  EXPECT_EQ(info["held_out_queries"][0]["object"], "chair");
  EXPECT_EQ(info["held_out_queries"][1]["id"], "q004");
  EXPECT_EQ(info["inputs"]["held_out_queries"], (nlohmann::json{"q001", "q004"}));

  TrainStageOptions ref = o;
  ref.workspace = without;
  ref.hold_out_file = dir_.path() / "held_lamp.txt";
  WriteFileAtomic(ref.hold_out_file, "q004\n");
  RunTrainStage(ref);
  const FieldFiles a = ReadField(scene_.ws / "field"), b = ReadField(without / "field");
  ASSERT_EQ(a.lift_vote.size(), b.lift_vote.size());
  EXPECT_EQ(a.lift_vote, b.lift_vote);  // the ruined masks were not used
  // Pooled with q001's ruined masks, the chair's votes differ: the test can fail.
  o.hold_out_file = ref.hold_out_file;
  o.force = true;
  RunTrainStage(o);
  const FieldFiles pooled = ReadField(scene_.ws / "field");
  EXPECT_NE(std::vector<float>(pooled.lift_vote.begin(), pooled.lift_vote.begin() + static_cast<std::ptrdiff_t>(a.num_gaussians)),
            std::vector<float>(a.lift_vote.begin(), a.lift_vote.begin() + static_cast<std::ptrdiff_t>(a.num_gaussians)));

  // Bad lists: an unknown id, every query, an empty or missing file; nothing is written.
  const std::string before = ReadFile(scene_.ws / "field/config.json");
  auto refused = [&](const std::string& content, const std::string& part) {
    WriteFileAtomic(held, content);
    o.hold_out_file = held;
    try {
      RunTrainStage(o);
      ADD_FAILURE() << "expected InputError containing '" << part << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
    EXPECT_EQ(ReadFile(scene_.ws / "field/config.json"), before);
  };
  refused("q001\nq999\n", "'q999' is no query");
  refused("q000\nq001\nq002\nq003\nq004\n", "every query");
  refused("# nothing\n\n", "no query id");
  fs::remove(held);
  o.hold_out_file = held;
  EXPECT_THROW(RunTrainStage(o), InputError);
}


// The field's recipe that the lifted votes make possible: features from the
// votes, the contrastive pool sized by them, a light contrastive weight and
// the weights' moving average.
TrainStageOptions VoteRecipe(TrainStageOptions o) {
  o.train.lr_field = 1e-2;
  o.train.features_from_votes = true;
  o.train.pool_votes = true;
  o.train.lambda_con = 0.1;
  o.train.ema_decay = 0.95;
  return o;
}

TEST_F(TrainStageTest, ResumeWithVotesAndTheAverageContinuesBitForBit) {
  RunTrainStage(VoteRecipe(SmallRun(scene_, 24)));
  const AlignedVector<float> want = ReadField(scene_.ws / "field").params;
  std::atomic<bool> stop{false};
  TrainStageOptions first = VoteRecipe(SmallRun(scene_, 24));
  first.force = true;
  first.stop_requested = &stop;
  first.on_step = [&](const StepReport& r, double) {
    if (r.step == 9) stop = true;
  };
  EXPECT_TRUE(RunTrainStage(first).interrupted);
  TrainStageOptions second = VoteRecipe(SmallRun(scene_, 24));
  second.resume = true;
  EXPECT_EQ(RunTrainStage(second).start_step, 9);
  EXPECT_EQ(ReadField(scene_.ws / "field").params, want);
  // The field holds the average, not the last step's weights.
  const TrainerState state = ReadTrainerCheckpoint(scene_.ws / "field/checkpoint/state.bin", nlohmann::json::object(),
                                                   want.size());
  EXPECT_EQ(state.average, want);
  EXPECT_NE(state.params, want);
}

// Started from the votes (the features, or steps fitting the votes), the
// first render steps' loss is lower than from the paper's cold start.
TEST_F(TrainStageTest, StartingFromTheVotesLowersTheFirstRenderLosses) {
  auto first_render_losses = [&](TrainStageOptions o) {
    double sum = 0;
    int count = 0;
    o.force = true;
    o.on_step = [&](const StepReport& r, double) {
      if (!r.warm && count < 8) sum += r.losses.two_view, ++count;
    };
    RunTrainStage(o);
    EXPECT_EQ(count, 8);
    return sum / count;
  };
  TrainStageOptions cold = SmallRun(scene_, 8);
  cold.train.lr_field = 1e-2;
  const double from_cold = first_render_losses(cold);
  TrainStageOptions features = cold;
  features.train.features_from_votes = true;
  const double from_features = first_render_losses(features);
  TrainStageOptions fitted = cold;
  fitted.train.warm_start_steps = 30;
  fitted.train.steps = 38;
  fitted.train.vote_balance = true;
  const double from_fit = first_render_losses(fitted);
  std::cout << "first render losses: cold " << from_cold << ", features from votes " << from_features
            << ", after fitting the votes " << from_fit << "\n";
  EXPECT_LT(from_features, from_cold);  // (measured: 1.058 against 1.142)
  EXPECT_LT(from_fit, 0.9 * from_cold);  // (0.642)
}

}  // namespace
}  // namespace carf::refer
