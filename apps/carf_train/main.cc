// carf_train: the CaRF referring field over the workspace's pretrained
// Gaussians (docs/refer.md). Writes WS/field/.
#include <atomic>
#include <csignal>
#include <iostream>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/flag_override.h"
#include "carf/core/log.h"
#include "carf/core/progress.h"
#include "carf/refer/train_stage.h"
#include "carf/splat/device_raster.h"

namespace {

std::atomic<bool> g_stop{false};

extern "C" void OnSigint(int) { g_stop.store(true); }

template <typename T>
using Override = carf::FlagOverride<T>;

int RunTrain(int argc, char** argv) {
  std::signal(SIGINT, OnSigint);  // first: a Ctrl-C at any point saves a checkpoint
  CLI::App app{"Train the CaRF referring field (camera-aware, cross-view aligned) over WS/gaussians; writes "
               "WS/field/{field.safetensors,config.json,log.csv,checkpoint/}."};
  carf::CommonFlags common;
  std::string init_features = "zero";
  std::string workspace, method = "field", preset = "paper", device = "auto", fusion = "mlp", selection = "cosine", test_views,
                         text_model, hold_out;
  bool no_cam = false, resume = false, force = false, check = false, text_mean = false, scaled_softmax = false,
       logit_scale = false;
  double cache_mb = -1;
  int64_t checkpoint_every = 500, log_every = 10;
  Override<int64_t> steps, lr_warmup, warm_start;
  Override<int> views, max_side, queries_per_step;
  Override<double> pair_weight, lambda_2view, lambda_con, min_overlap, lr_field, lr_text, lr_camera, lr_final,
      lr_features, lambda_vote, ema;
  Override<bool> view_agreement, pool_votes, vote_balance, text_standardise, lift_guard;
  Override<uint64_t> seed;
  carf::refer::LiftOptions lift;
  std::string lift_pool = "object";
  app.add_option("-w,--workspace", workspace, "Workspace folder")->required();
  app.add_option("--method", method,
                 "field (train the referring field) or lift (no training: each Gaussian's share of its rendered "
                 "weight inside the pseudo masks, thresholded at 0.5; answers only the trained queries)")
      ->check(CLI::IsMember({"field", "lift"}))
      ->capture_default_str();
  app.add_option("--preset", preset, "quick (150 steps of 8 queries at lr 1e-2, features from the lifted votes, contrastive pool sized by them, "
                 "lambda_con 0.1, weights averaged, word states standardised: for CPUs and small scenes) or paper (30000 steps of one query)")
      ->check(CLI::IsMember({"quick", "paper"}))
      ->capture_default_str();
  steps.Add(app, "--steps", "Training steps (paper 30000, quick 150)");
  views.Add(app, "--views", "GCLA views per step: 1 = single view (ReferSplat), 2 = the paper (default 2)");
  queries_per_step.Add(app, "--queries-per-step",
                       "Queries per step, each with its GCLA views (paper 1, quick 8): they share one pass of the "
                       "per-Gaussian MLPs");
  pair_weight.Add(app, "--pair-weight", "alpha: the anchor view's share of L_2view (default 0.5)");
  lambda_2view.Add(app, "--lambda-2view", "Weight of L_2view (default 1)");
  lambda_con.Add(app, "--lambda-con", "Weight of the contrastive loss (paper 1, quick 0.1)");
  min_overlap.Add(app, "--min-overlap", "Least covisibility overlap of a GCLA pair (default 0.3)");
  lr_field.Add(app, "--lr", "Learning rate of the features and the interaction (paper 2.5e-3, quick 1e-2)");
  lr_text.Add(app, "--lr-text", "Learning rate of the text MLP (default 1e-4)");
  lr_camera.Add(app, "--lr-camera", "Learning rate of the camera MLP (default 1e-4)");
  lr_final.Add(app, "--lr-final", "Every rate follows a cosine down to this fraction at the last step (1 = constant, the paper)");
  lr_features.Add(app, "--lr-features", "Learning rate of the per-Gaussian features (default: --lr's)");
  lr_warmup.Add(app, "--lr-warmup", "Steps of a linear warm-up of every rate from 0 (default 0)");
  warm_start.Add(app, "--warm-start",
                 "Steps that first fit the field's logits to the lifted votes (BCE weighted by support, no renders; "
                 "default 0)");
  lambda_vote.Add(app, "--lambda-vote", "Weight of the lifted votes' per-Gaussian BCE beside the renders (default 0)");
  view_agreement.Add(app, "--view-agreement",
                     "Weigh each render view by the IoU of its pseudo mask with the votes' render (true/false, default false; quick true)");
  vote_balance.Add(app, "--vote-balance",
                   "The vote terms weigh the lift's selected Gaussians and the rest half each, else by support "
                   "(true/false, default false)");
  pool_votes.Add(app, "--pool-votes",
                 "The contrastive loss pools as many Gaussians as the query's lift selects (true/false; quick true)");
  lift_guard.Add(app, "--lift-guard",
                 "After training, answer the trained queries of an object with the lift where the lift's renders "
                 "agree more with its pseudo masks (true/false; quick true)");
  app.add_option("--lift-revote", lift.revote,
                 "The lift: rounds of voting again with each mask weighted by its IoU with the last votes' render "
                 "(0 = one vote, FlashSplat's)")
      ->capture_default_str();
  app.add_option("--lift-pool", lift_pool,
                 "The lift: object (the queries of one object share their masks' evidence) or query (one vote each)")
      ->check(CLI::IsMember({"object", "query"}))
      ->capture_default_str();
  app.add_option("--lift-fit", lift.fit_steps,
                 "The lift: Adam steps fitting each query's per-Gaussian logits to its masks' renders (0 = the "
                 "+-1 rule; helps with clean masks, see docs/refer.md)")
      ->capture_default_str();
  app.add_option("--lift-fit-lr", lift.fit_lr, "The lift's fit: Adam's step in logit units")->capture_default_str();
  CLI::Option* init_option =
      app.add_option("--init-features", init_features,
                     "Initial per-Gaussian features: zero (the paper) or votes (the lifted votes' principal components; quick)")
          ->check(CLI::IsMember({"zero", "votes"}));
  ema.Add(app, "--ema", "Decay of the weights' moving average that the field is written with (0 = off: paper; quick 0.95)");
  max_side.Add(app, "--max-side", "Longest side of the training renders, 0 = the undistorted size (default 0)");
  seed.Add(app, "--seed", "Random seed (default 0)");
  CLI::Option* no_cam_option = app.add_flag("--no-cam", no_cam, "No camera conditioning (CAM off)");
  text_standardise.Add(app, "--text-standardise",
                       "Standardise the word states per dimension by the training queries' words (true/false; "
                       "quick true, paper false: as they are)");
  CLI::Option* text_mean_option =
      app.add_flag("--text-mean", text_mean, "The logit's text direction is the words' mean embedding (the paper: their sum)");
  CLI::Option* scaled_option = app.add_flag(
      "--scaled-softmax", scaled_softmax, "Scale the softmax over Gaussians by 1/sqrt(d) (the paper: unscaled)");
  CLI::Option* logit_scale_option =
      app.add_flag("--logit-scale", logit_scale, "Learn a scale of the logits (init 1; the paper: none)");
  CLI::Option* fusion_option = app.add_option("--cam-fusion", fusion, "How the camera enters: mlp (the paper), post (after the logit), lang (into the words)")
      ->check(CLI::IsMember({"mlp", "post", "lang"}))
      ->capture_default_str();
  CLI::Option* selection_option = app.add_option("--selection", selection, "Contrastive pooling's ranking: cosine (CaRF) or lerf (ReferSplat)")
      ->check(CLI::IsMember({"cosine", "lerf"}))
      ->capture_default_str();
  app.add_option("--test-views", test_views,
                 "Held-out image names, one a line; recorded in workspace.json (default: the recorded split, "
                 "else every 8th image by name)");
  app.add_option("--hold-out-queries", hold_out,
                 "Query ids (first column of each line; a queries.txt excerpt works) not to train on: carf_eval "
                 "scores their phrasings as unseen text");
  app.add_option("--text-model", text_model, "Text model folder (default: $CARF_TEXT_MODEL or the installed MiniLM)");
  app.add_option("--cache-mb", cache_mb, "Memory for captured compositing weights in MB (default: a quarter of RAM; on the GPU 40 % of its free memory)");
  app.add_option("--checkpoint-every", checkpoint_every, "Steps between checkpoints, 0 = only at the end")
      ->capture_default_str();
  app.add_option("--log-every", log_every, "Steps between rows of field/log.csv")->capture_default_str();
  app.add_flag("--resume", resume, "Continue from WS/field/checkpoint/state.bin (same flags and inputs; --steps may grow; another thread count or device continues with its own rounding)");
  app.add_flag("--force", force, "Retrain even when up to date; with --test-views, re-split");
  app.add_flag("--check", check, "Print whether the stage is up to date (exit 0) or would run and why (exit 3); change nothing");
  app.add_option("--device", device, "cpu, cuda or auto")->capture_default_str();
  common.Add(app);
  int exit_code = 0;
  if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  common.Apply();
  if (method == "lift") {
    // The lift trains nothing: a training flag would be silently ignored, so it
    // is refused (--preset is accepted: carf_pipeline always passes one).
    const std::vector<std::pair<const char*, bool>> training_only = {
        {"--steps", steps.given()}, {"--views", views.given()},
        {"--queries-per-step", queries_per_step.given()}, {"--pair-weight", pair_weight.given()},
        {"--lambda-2view", lambda_2view.given()}, {"--lambda-con", lambda_con.given()},
        {"--min-overlap", min_overlap.given()}, {"--lr", lr_field.given()}, {"--lr-text", lr_text.given()},
        {"--lr-camera", lr_camera.given()}, {"--lr-final", lr_final.given()}, {"--seed", seed.given()},
        {"--lr-features", lr_features.given()}, {"--lr-warmup", lr_warmup.given()},
        {"--warm-start", warm_start.given()}, {"--lambda-vote", lambda_vote.given()},
        {"--view-agreement", view_agreement.given()}, {"--ema", ema.given()}, {"--pool-votes", pool_votes.given()},
        {"--vote-balance", vote_balance.given()}, {"--lift-guard", lift_guard.given()},
        {"--init-features", init_option->count() > 0},
        {"--text-mean", text_mean_option->count() > 0}, {"--text-standardise", text_standardise.given()}, {"--scaled-softmax", scaled_option->count() > 0},
        {"--logit-scale", logit_scale_option->count() > 0},
        {"--no-cam", no_cam_option->count() > 0}, {"--cam-fusion", fusion_option->count() > 0},
        {"--selection", selection_option->count() > 0}, {"--resume", resume}};
    for (const auto& [flag, given] : training_only) {
      if (given) carf::ThrowInput("--method lift trains nothing: {} applies to --method field only", flag);
    }
  }

  carf::refer::TrainStageOptions options;
  options.workspace = workspace;
  options.method = method == "lift" ? carf::refer::TrainMethod::kLift : carf::refer::TrainMethod::kField;
  options.train = preset == "quick" ? carf::refer::TrainOptions::Quick() : carf::refer::TrainOptions::Paper();
  carf::refer::TrainOptions& t = options.train;
  steps.ApplyTo(&t.steps);
  views.ApplyTo(&t.views);
  queries_per_step.ApplyTo(&t.queries_per_step);
  pair_weight.ApplyTo(&t.pair_weight);
  lambda_2view.ApplyTo(&t.lambda_2view);
  lambda_con.ApplyTo(&t.lambda_con);
  min_overlap.ApplyTo(&t.min_overlap);
  lr_field.ApplyTo(&t.lr_field);
  lr_text.ApplyTo(&t.lr_text);
  lr_camera.ApplyTo(&t.lr_camera);
  lr_final.ApplyTo(&t.lr_final);
  lr_features.ApplyTo(&t.lr_features);
  lr_warmup.ApplyTo(&t.lr_warmup);
  warm_start.ApplyTo(&t.warm_start_steps);
  lambda_vote.ApplyTo(&t.lambda_vote);
  view_agreement.ApplyTo(&t.view_agreement);
  lift_guard.ApplyTo(&t.lift_guard);
  ema.ApplyTo(&t.ema_decay);
  pool_votes.ApplyTo(&t.pool_votes);
  vote_balance.ApplyTo(&t.vote_balance);
  if (init_option->count() > 0) t.features_from_votes = init_features == "votes";
  max_side.ApplyTo(&t.max_side);
  seed.ApplyTo(&t.seed);
  lift.pool_objects = lift_pool == "object";
  t.lift = lift;
  t.Check();
  if (options.method == carf::refer::TrainMethod::kField && !t.uses_votes()) {
    for (const char* flag : {"--lift-revote", "--lift-pool", "--lift-fit", "--lift-fit-lr"}) {
      if (app.count(flag) > 0) {
        carf::log::Warn("{} has no effect: this field uses no votes (give --init-features votes, --lift-guard true, "
                        "--warm-start, ... or --preset quick)", flag);
      }
    }
  }
  options.model.cam_fusion = no_cam ? carf::refer::CamFusion::kNone : carf::refer::ParseCamFusion(fusion);
  options.model.selection = carf::refer::ParseSelection(selection);
  options.model.text_mean = text_mean;
  options.model.text_standardise = preset == "quick";  // a model switch, so the preset sets it here
  text_standardise.ApplyTo(&options.model.text_standardise);
  options.model.scaled_softmax = scaled_softmax;
  options.model.logit_scale = logit_scale;
  options.test_views_file = test_views;
  options.hold_out_file = hold_out;
  options.text_model_dir = text_model;
  options.resume = resume;
  options.force = force;
  options.check = check;
  options.cache_mb = cache_mb;
  options.checkpoint_every = checkpoint_every;
  options.log_every = log_every;
  options.device = carf::splat::ResolveRasterDevice(device);

  carf::ProgressBar bar("train", options.method == carf::refer::TrainMethod::kLift ? 1 : t.steps);
  std::optional<int64_t> first;
  options.stop_requested = &g_stop;
  options.on_step = [&](const carf::refer::StepReport& r, double) {
    if (!first) {
      first = r.step - 1;
      bar.SetTotal(t.steps - *first);
    }
    bar.Set(r.step - *first);
    bar.SetStatus(fmt::format("step {} loss {:.4f} (2view {:.4f} con {:.4f})", r.step, r.losses.total,
                              r.losses.two_view, r.losses.contrastive));
  };
  const carf::refer::TrainStageResult result = carf::refer::RunTrainStage(options);
  bar.Finish();
  std::cout << carf::refer::FormatTrainSummary(result) << std::flush;
  return result.interrupted ? 130 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_train", [&] { return RunTrain(argc, argv); });
}
