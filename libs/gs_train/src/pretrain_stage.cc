#include "carf/gs_train/pretrain_stage.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/image_write.h"
#include "carf/core/kill_point.h"
#include "carf/core/log.h"
#include "carf/core/stage.h"
#include "carf/core/test_split.h"
#include "carf/core/training_loop.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/gs_train/checkpoint_io.h"
#include "carf/gs_train/init_gaussians.h"
#include "carf/splat/ply_io.h"

namespace carf::gs_train {

namespace {

using nlohmann::json;

constexpr const char* kLogHeader = "step,loss,l1,ssim,psnr,num_gaussians,seconds\n";

std::string ModelFingerprint(const fs::path& dir) {
  const bool binary = colmap::DetectModelFormat(dir) == colmap::ModelFormat::kBinary;
  const std::string ext = binary ? ".bin" : ".txt";
  return FingerprintFiles(dir, {fs::path("cameras" + ext), fs::path("images" + ext), fs::path("points3D" + ext)});
}

std::string TrainViewsKey(const fitting::ViewSet& views) {
  std::string key;
  for (size_t i : views.TrainIndices()) {
    const fitting::TrainingView& v = views.views()[i];
    key += fmt::format("{} {}x{};", v.name, v.camera.width, v.camera.height);
  }
  return FingerprintString(key);
}

struct Evaluation {
  int64_t step = 0;
  std::vector<ViewMetric> views;
  double mean_psnr = 0, mean_ssim = 0;
};

Evaluation Evaluate(const fitting::ViewSet& views, const TrainerState& state, const splat::RasterOptions& raster,
                    const fs::path* render_dir) {
  Evaluation ev;
  ev.step = state.step;
  const std::vector<size_t> test = views.TestIndices();
  for (size_t i : test) {
    const fitting::TrainingView& v = views.views()[i];
    const auto target = views.Image(i);
    const ViewEvaluation e = EvaluateView(state.gaussians, v.camera, *target, raster);
    ev.views.push_back({v.name, e.psnr, e.ssim});
    ev.mean_psnr += e.psnr;
    ev.mean_ssim += e.ssim;
    if (render_dir) {
      fs::path name = fs::path(v.name);
      name.replace_extension(".png");
      const fs::path out = *render_dir / name;
      fs::create_directories(out.parent_path());
      WritePngAtomic(out, PlanarRgbToBgr(e.image.data(), v.camera.width, v.camera.height));
    }
  }
  if (!test.empty()) {
    ev.mean_psnr /= static_cast<double>(test.size());
    ev.mean_ssim /= static_cast<double>(test.size());
  }
  return ev;
}

json EvaluationJson(const Evaluation& ev) {
  json views = json::array();
  for (const ViewMetric& m : ev.views) views.push_back({{"name", m.name}, {"psnr", m.psnr}, {"ssim", m.ssim}});
  return {{"step", ev.step}, {"mean_psnr", ev.mean_psnr}, {"mean_ssim", ev.mean_ssim}, {"views", views}};
}

// The undistorted views, the workspace's test split held out (made, or
// checked against --test-views, by ResolveTestSplit).
fitting::ViewSet LoadViews(Workspace& ws, const PretrainStageOptions& options) {
  const PretrainOptions& po = options.pretrain;
  const fs::path model_dir = ws.Path(layout::kUndistortedModel);
  if (!colmap::IsModelDirectory(model_dir)) {
    ThrowInput("{}: no undistorted sparse model in {}; run carf_sfm first", ws.root().string(), layout::kUndistortedModel);
  }
  fitting::ViewLoadOptions view_options = po.views;
  std::vector<std::string> names;
  for (const auto& [id, image] : colmap::ReadReconstruction(model_dir).images) names.push_back(image.name);
  const TestSplit split = ResolveTestSplit(ws, names, options.test_views_file, options.force, po.views.test_every);
  view_options.use_test_views = true;
  view_options.test_views = split.test_views;
  return fitting::ViewSet::Load(ws.Path(layout::kUndistortedImages), model_dir, view_options);
}

// Where pretraining starts: Gaussians from the sparse model (or a random
// cloud), or the checkpoint of the same options and views (--resume).
struct PretrainStart {
  TrainerState state;
  TrainingLog history;      // log.csv's rows; with --resume, those of the runs before
  json checkpoint_options;  // what the checkpoint records and a resume must match
};

PretrainStart StartOrResume(const PretrainStageOptions& options, const json& flags, const json& inputs,
                            const fitting::ViewSet& views, const std::vector<size_t>& train, double extent,
                            const Workspace& ws, PretrainStageResult* result) {
  const PretrainOptions& po = options.pretrain;
  PretrainStart start;
  // The step count may grow on a resume; everything else must match.
  start.checkpoint_options = flags;
  start.checkpoint_options.erase("steps");
  start.checkpoint_options["train_views"] = inputs["train_views"];
  if (options.resume) {
    if (!fs::is_regular_file(result->checkpoint_path)) {
      ThrowInput("--resume: no checkpoint at {}", result->checkpoint_path.string());
    }
    Checkpoint ckpt = ReadCheckpoint(result->checkpoint_path);
    if (ckpt.options != start.checkpoint_options) {
      ThrowInput("--resume: {} was written with other options or views; rerun without --resume or with the same flags",
                 result->checkpoint_path.string());
    }
    start.state = std::move(ckpt.state);
    start.history = ResumeTrainingLog(ws.Path(layout::kPretrainCheckpointLog), kLogHeader);
    log::Info("resuming from step {} ({} Gaussians)", start.state.step, start.state.gaussians.size());
    return start;
  }
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (size_t i : train) center += views.views()[i].center;
  center /= static_cast<double>(train.size());
  fitting::Rng init_rng(po.train.seed ^ 0x9e3779b97f4a7c15ULL);
  bool random = false;
  splat::GaussianSet initial = InitialGaussians(views.model(), center, extent, po.train.init, &init_rng, &random);
  result->random_init = random;
  if (random) {
    log::Warn("the sparse model has {} points (< {}); starting from a random cloud of {}",
              views.model().points3D.size(), po.train.init.min_points, initial.size());
  }
  start.state.Initialise(std::move(initial), po.train.seed);
  return start;
}

// The Gaussians, their checkpoint and log and the held-out metrics into the
// staged gaussians/ (the final evaluation runs here); the record's results.
json WriteOutputs(const fs::path& out_dir, const PretrainOptions& po, const fitting::ViewSet& views, const PretrainStart& start,
                  const splat::RasterOptions& eval_raster, std::vector<Evaluation> evaluations, size_t num_train_views,
                  PretrainStageResult* result) {
  const TrainerState& state = start.state;
  fs::create_directories(out_dir / "checkpoint");
  const fs::path render_dir = out_dir / "renders";
  const Evaluation final_eval = Evaluate(views, state, eval_raster, po.save_test_renders ? &render_dir : nullptr);
  evaluations.push_back(final_eval);
  splat::WriteGaussiansPly(state.gaussians, out_dir / "point_cloud.ply");
  WriteCheckpoint(state, start.checkpoint_options, out_dir / "checkpoint" / "state.bin");
  WriteFileAtomic(out_dir / "checkpoint" / "log.csv", std::string(kLogHeader) + start.history.rows);
  WriteFileAtomic(out_dir / "log.csv", std::string(kLogHeader) + start.history.rows);
  json evals = json::array();
  for (const Evaluation& ev : evaluations) evals.push_back(EvaluationJson(ev));
  const json metrics = {{"step", state.step},
                        {"num_gaussians", state.gaussians.size()},
                        {"num_train_views", num_train_views},
                        {"num_test_views", result->num_test_views},
                        {"lpips", nullptr},
                        {"final", EvaluationJson(final_eval)},
                        {"evaluations", evals}};
  WriteFileAtomic(out_dir / "metrics.json", metrics.dump(2) + "\n");

  result->test_metrics = final_eval.views;
  result->mean_psnr = final_eval.mean_psnr;
  result->mean_ssim = final_eval.mean_ssim;
  return {{"steps", state.step},
          {"num_gaussians", state.gaussians.size()},
          {"mean_psnr", final_eval.mean_psnr},
          {"mean_ssim", final_eval.mean_ssim},
          {"random_init", result->random_init},
          {"resumed_from", result->start_step}};
}

// The stage in its opened workspace: decide, train (resumable), evaluate, commit.
PretrainStageResult PretrainInWorkspace(Workspace& ws, const PretrainStageOptions& options) {
  StageRun run(ws, kPretrainStageName);
  auto elapsed = [&] { return run.Seconds(); };
  const PretrainOptions& po = options.pretrain;
  const fs::path model_dir = ws.Path(layout::kUndistortedModel);
  const fitting::ViewSet views = LoadViews(ws, options);
  const std::vector<size_t> train = views.TrainIndices();
  if (train.empty()) ThrowInput("no training view: all {} images are held out (--test-every)", views.views().size());

  PretrainStageResult result;
  result.num_train_views = train.size();
  result.num_test_views = views.TestIndices().size();
  result.checkpoint_path = ws.Path(layout::kPretrainCheckpoint);

  json flags = po.ToJson();
  const json inputs = {{"model", layout::kUndistortedModel}, {"model_fingerprint", ModelFingerprint(model_dir)},
                       {"train_views", TrainViewsKey(views)}};
  if (run.UpToDate(inputs, flags, ws.Path(layout::kGaussiansPly), options.force || options.resume, options.check)) {
    result.skipped_up_to_date = true;
    const StageRecord rec = ws.Stage(kPretrainStageName);
    result.final_step = rec.results.value("steps", int64_t{0});
    result.num_gaussians = rec.results.value("num_gaussians", size_t{0});
    result.mean_psnr = rec.results.value("mean_psnr", 0.0);
    result.mean_ssim = rec.results.value("mean_ssim", 0.0);
    return result;
  }

  const double extent = views.SceneExtent();
  PretrainStart start = StartOrResume(options, flags, inputs, views, train, extent, ws, &result);
  TrainerState& state = start.state;
  const json& ckpt_options = start.checkpoint_options;
  TrainingLog& history = start.history;
  result.start_step = state.step;

  TrainScratch scratch;
  scratch.raster.device = options.device;
  splat::RasterOptions eval_raster;
  eval_raster.device = options.device;
  eval_raster.background = po.train.background;
  eval_raster.render_depth = false;
  auto save_checkpoint = [&] {
    SyncTrainerState(&scratch, &state);
    WriteCheckpoint(state, ckpt_options, result.checkpoint_path);
    WriteFileAtomic(ws.Path(layout::kPretrainCheckpointLog), std::string(kLogHeader) + history.rows);
    KillPoint("checkpoint.written");
  };
  std::vector<Evaluation> evaluations;
  splat::RasterCamera coarse_camera;  // coarse-to-fine: the step's view at its downscale
  fitting::ViewImage coarse_image;
  auto train_step = [&] {
    const size_t view = train[NextTrainView(train.size(), &state)];
    const fitting::TrainingView& tv = views.views()[view];
    StepReport report;
    try {
      const std::shared_ptr<const fitting::ViewImage> image = views.Image(view);
      const int level = po.DownscaleLevel(state.step + 1);
      if (level == 0) {
        report = TrainStep(po.train, extent, tv.camera, *image, &state, &scratch);
      } else {
        fitting::DownsampleView(tv.camera, *image, level, &coarse_camera, &coarse_image);
        report = TrainStep(po.train, extent, coarse_camera, coarse_image, &state, &scratch);
      }
    } catch (const InputError&) {
      throw;
    } catch (const Error& e) {
      const std::string message =
          fmt::format("{}; the last good checkpoint is kept at {}", e.what(), result.checkpoint_path.string());
      throw Error(message);  // recorded as the stage's failure by RecordingFailure
    }
    if (report.step % po.log_every == 0 || report.step == po.train.steps) {
      history.rows += fmt::format("{},{:.6f},{:.6f},{:.6f},{:.4f},{},{:.3f}\n", report.step, report.loss, report.l1,
                                  report.ssim, report.psnr, report.num_gaussians, history.seconds_offset + elapsed());
    }
    if (options.on_step) options.on_step(report, elapsed());
    if (std::find(po.eval_steps.begin(), po.eval_steps.end(), state.step) != po.eval_steps.end() &&
        state.step < po.train.steps) {
      SyncTrainerState(&scratch, &state);
      evaluations.push_back(Evaluate(views, state, eval_raster, nullptr));
      log::Info("step {}: held-out PSNR {:.2f} dB, SSIM {:.4f}", state.step, evaluations.back().mean_psnr,
                evaluations.back().mean_ssim);
    }
  };
  result.interrupted = !RunTrainingLoop({po.train.steps, po.checkpoint_every, options.stop_requested},
                                        [&] { return state.step; }, train_step, save_checkpoint);
  SyncTrainerState(&scratch, &state);
  result.final_step = state.step;
  result.num_gaussians = state.gaussians.size();
  if (result.interrupted) {
    result.seconds = elapsed();
    return result;
  }

  const json results = WriteOutputs(run.Staged(layout::kGaussiansDir), po, views, start, eval_raster,
                                    std::move(evaluations), train.size(), &result);
  result.seconds = run.Commit({layout::kGaussiansDir}, flags, inputs, results);
  return result;
}

}  // namespace

PretrainStageResult RunPretrainStage(const PretrainStageOptions& options) {
  options.pretrain.Check();
  Workspace ws = Workspace::Open(options.workspace, options.check ? Workspace::Mode::kReadOnly : Workspace::Mode::kExisting);
  return RecordingFailure(ws, kPretrainStageName, [&] { return PretrainInWorkspace(ws, options); });
}

std::string FormatPretrainSummary(const PretrainStageResult& r) {
  std::ostringstream out;
  if (r.skipped_up_to_date) {
    out << fmt::format("pretrain: up to date ({} steps, {} Gaussians, held-out PSNR {:.2f} dB)\n", r.final_step,
                       r.num_gaussians, r.mean_psnr);
    return out.str();
  }
  if (r.interrupted) {
    out << fmt::format("pretrain: interrupted at step {}; checkpoint saved to {} (continue with --resume)\n",
                       r.final_step, r.checkpoint_path.string());
    return out.str();
  }
  out << fmt::format("pretrain: {} steps (from {}), {} Gaussians, {} train / {} test views, {:.1f} s\n",
                     r.final_step, r.start_step, r.num_gaussians, r.num_train_views, r.num_test_views, r.seconds);
  for (const ViewMetric& m : r.test_metrics) {
    out << fmt::format("  {}  PSNR {:.2f} dB  SSIM {:.4f}\n", m.name, m.psnr, m.ssim);
  }
  if (!r.test_metrics.empty()) {
    out << fmt::format("  mean  PSNR {:.2f} dB  SSIM {:.4f}\n", r.mean_psnr, r.mean_ssim);
  }
  return out.str();
}

}  // namespace carf::gs_train
