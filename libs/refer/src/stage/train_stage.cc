#include "carf/refer/train_stage.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <deque>
#include <fstream>
#include <functional>
#include <memory>
#include <numeric>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/kill_point.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/log.h"
#include "carf/core/test_split.h"
#include "carf/core/thread_pool.h"
#include "carf/core/stage.h"
#include "carf/core/workspace.h"
#include "carf/core/training_loop.h"
#include "carf/core/workspace_layout.h"
#include "carf/refer/field_io.h"
#include "carf/refer/lift.h"
#include "carf/refer/lift_guard.h"
#include "train_inputs.h"
#include "carf/refer/training_data.h"
#include "carf/refer/view_renderer.h"
#if defined(CARF_WITH_CUDA)
#include "carf/refer/device_trainer.h"
#include "carf/refer/device_view_renderer.h"
#endif
#include "carf/text/model_location.h"
#include "carf/text/text_encoder.h"

namespace carf::refer {

namespace {

using nlohmann::json;

// l_vote: the vote terms' BCE; clipped: the share of the steps since the last
// row whose gradient was clipped.
constexpr const char* kLogHeader = "step,loss,l_2view,l_con,l_vote,tau,grad_norm,clipped,steps_per_s,seconds\n";

std::string InputFingerprint(const Workspace& ws, const char* relative) {
  return fs::exists(ws.Path(relative)) ? FingerprintFile(ws.Path(relative)) : "absent";
}

// The masks' fingerprint: the manifest plus every mask file it lists.
std::string MasksFingerprint(const Workspace& ws) {
  std::vector<fs::path> files = {"manifest.json"};
  for (const auto& entry : fs::recursive_directory_iterator(ws.Path(layout::kMasksDir))) {
    if (entry.is_regular_file() && entry.path().filename() != "manifest.json") {
      files.push_back(fs::relative(entry.path(), ws.Path(layout::kMasksDir)));
    }
  }
  std::sort(files.begin() + 1, files.end());
  return FingerprintFiles(ws.Path(layout::kMasksDir), files);
}

// The renders and the step of the chosen device, behind one interface.
struct StepRunner {
  std::function<StepReport(TrainerState*)> step;
  std::function<void(TrainerState*)> sync = [](TrainerState*) {};
  size_t cached_views = 0, cache_bytes = 0;
  // With --lift-guard: compares the written field with the lift (lift_guard.h)
  // and records the guarded queries in it.
  std::function<void(FieldFiles*)> guard;
  std::shared_ptr<void> owner;  // what step and sync refer to
};

// The lifted votes of every query into the training set (the vote terms'
// targets), and where view agreement or the guard use it the votes'
// agreement with every mask (MaskAgreements), measured once into *agreement
// (with view_agreement also into each query's TrainQuery::agreement).
std::vector<QueryVotes> AddVotes(const TrainOptions& options, ViewRenderer& renderer, TrainingSet* set,
                                 MaskWeights* agreement) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<QueryVotes> votes = Lift(*set, renderer, options.lift);
  set->votes = MakeVoteTargets(votes, options.vote_balance);
  for (size_t q = 0; q < set->queries.size(); ++q) {
    if (!set->queries[q].mask_views.empty() && set->votes[q].ids.empty()) {
      log::Warn("query {} (\"{}\"): no Gaussian is visible in its masked views; it has no vote term",
                set->queries[q].id, set->queries[q].text);
    }
  }
  if (options.view_agreement || options.lift_guard) {
    *agreement = MaskAgreements(votes, *set, renderer);
    if (options.view_agreement) {
      for (size_t q = 0; q < set->queries.size(); ++q) set->queries[q].agreement = (*agreement)[q];
    }
  }
  log::Info("lifted votes of {} queries in {:.1f} s", set->queries.size(),
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return votes;
}

// The guard's step (lift_guard.h): the field's logits under the mean camera
// against the lift (its agreement with each mask: AddVotes's) on the training
// masks; the objects the lift wins answered by it.
void GuardField(const FieldLayout& layout, const TrainingSet& set, const std::vector<QueryVotes>& lift,
                const MaskWeights& lift_agreement, ViewRenderer& renderer, FieldFiles* field) {
  const auto start = std::chrono::steady_clock::now();
  FieldObjective<float> model(layout);
  std::vector<const Mat<float>*> words;
  for (const TrainQuery& q : set.queries) words.push_back(&q.words);
  const std::vector<std::vector<float>> logits =
      model.LogitsOfTexts(field->params.data(), set.positions, words, RowVec<float>::Zero(kCameraDescriptorSize));
  const GuardDecision d = GuardByObject(set, renderer, lift, logits, &lift_agreement);
  json rows = json::array();
  for (size_t q = 0; q < set.queries.size(); ++q) {
    rows.push_back({{"id", set.queries[q].id}, {"field_agreement", d.field_agreement[q]},
                    {"lift_agreement", d.lift_agreement[q]}, {"z", d.z[q]}, {"answer", d.use_lift[q] ? "lift" : "field"}});
    if (!d.use_lift[q]) continue;
    field->guarded.push_back(q);
    const std::vector<float> l = LiftLogits(lift[q]);
    field->guard_logit.insert(field->guard_logit.end(), l.begin(), l.end());
  }
  field->info["guard"] = {{"rule", fmt::format("per object, the lift answers where its renders agree more with the training masks "
                                               "by over {} standard errors", kGuardZ)},
                          {"lifted", field->guarded}, {"queries", rows}};
  std::set<std::string> objects;
  for (size_t q : field->guarded) objects.insert(set.objects.empty() ? set.queries[q].id : set.objects[static_cast<size_t>(set.queries[q].object)]);
  log::Info("guard: {} of {} queries ({} objects) answered by the lift, {:.1f} s", field->guarded.size(), set.queries.size(),
            objects.size(), std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
}

StepRunner MakeCpuRunner(const FieldLayout& layout, const TrainOptions& options, TrainingData& data,
                         const std::vector<int>& used_views, size_t budget) {
  struct Owner {
    ViewRenderer renderer;
    std::unique_ptr<VoteViews> vote_views;
    std::unique_ptr<Trainer> trainer;
    std::vector<QueryVotes> lift;
    MaskWeights lift_agreement;  // with view agreement or the guard (AddVotes)
    Owner(const TrainingData& d) : renderer(d.gaussians, d.cameras, splat::RasterDevice::kCpu) {}
  };
  auto owner = std::make_shared<Owner>(data);
  StepRunner r;
  r.cached_views = owner->renderer.CaptureWeights(used_views, budget);
  r.cache_bytes = owner->renderer.cache_bytes();
  {
    // How many Gaussians any captured training render uses (the rest only enter the global softmax).
    std::vector<float> best(data.gaussians.size(), 0.0f);
    for (int v : used_views) {
      if (const splat::CompositingWeights* w = owner->renderer.weights(v)) {
        for (size_t e = 0; e < w->ids.size(); ++e) best[w->ids[e]] = std::max(best[w->ids[e]], w->weights[e]);
      }
    }
    size_t any = 0, visible = 0;
    for (float b : best) {
      any += b > 0;
      visible += b >= 1.0f / 255.0f;
    }
    log::Info("{} of {} Gaussians appear in a captured training render ({} with a weight >= 1/255)", any,
              best.size(), visible);
  }
  LogitRenderer<float>* renderer = &owner->renderer;
  if (options.uses_votes()) {
    owner->lift = AddVotes(options, owner->renderer, &data.set, &owner->lift_agreement);
    owner->vote_views = std::make_unique<VoteViews>(owner->renderer, data.set.views.size(), data.set.votes,
                                                    data.gaussians.size());
    renderer = owner->vote_views.get();
  }
  owner->trainer = std::make_unique<Trainer>(layout, options, data.set, *renderer);
  r.step = [o = owner.get()](TrainerState* s) { return o->trainer->Step(s); };
  if (options.lift_guard) {
    r.guard = [o = owner.get(), &layout, &set = data.set](FieldFiles* field) { GuardField(layout, set, o->lift, o->lift_agreement, o->renderer, field); };
  }
  r.owner = owner;
  return r;
}

// The captured weights' default budget on the device (a share of its free memory).
size_t DeviceBudgetBytes() {
#if defined(CARF_WITH_CUDA)
  return DeviceViewRenderer::DefaultBudgetBytes();
#else
  return 0;  // unreachable: MakeCudaRunner refuses first
#endif
}

StepRunner MakeCudaRunner(const FieldLayout& layout, const TrainOptions& options, const TrainingData& data,
                          const std::vector<int>& used_views, size_t budget) {
#if defined(CARF_WITH_CUDA)
  struct Owner {
    DeviceViewRenderer renderer;
    DeviceTrainer trainer;
    Owner(const FieldLayout& l, const TrainOptions& o, const TrainingData& d)
        : renderer(d.gaussians, d.cameras), trainer(l, o, d.set, renderer) {}
  };
  auto owner = std::make_shared<Owner>(layout, options, data);
  StepRunner r;
  r.cached_views = owner->renderer.CaptureWeights(used_views, budget);
  r.cache_bytes = owner->renderer.cache_bytes();
  r.step = [o = owner.get()](TrainerState* s) { return o->trainer.Step(s); };
  r.sync = [o = owner.get()](TrainerState* s) { o->trainer.Sync(s); };
  r.owner = owner;
  return r;
#else
  (void)layout, (void)options, (void)data, (void)used_views, (void)budget;
  ThrowInput("--device cuda: this build has no CUDA backend (nvcc was not found when it was built)");
#endif
}

}  // namespace

size_t CacheBudgetBytes(double cache_mb) {
  if (cache_mb >= 0) return static_cast<size_t>(cache_mb * 1024.0 * 1024.0);
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
  const double physical = pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 4e9;
  return static_cast<size_t>(physical / 4);
}

// The ids of --hold-out-queries: the first field of every line that is not
// blank or a comment, so a plain id list and a queries.txt excerpt both work.
std::vector<std::string> ReadHeldOutIds(const fs::path& file) {
  std::ifstream in(file);
  if (!in) ThrowInput("--hold-out-queries {}: cannot read the file", file.string());
  std::vector<std::string> ids;
  std::string line;
  while (std::getline(in, line)) {
    const size_t begin = line.find_first_not_of(" \t\r\xEF\xBB\xBF");
    if (begin == std::string::npos || line[begin] == '#') continue;
    const std::string id = line.substr(begin, line.find_first_of(" \t\r", begin) - begin);
    if (std::find(ids.begin(), ids.end(), id) == ids.end()) ids.push_back(id);
  }
  if (ids.empty()) ThrowInput("--hold-out-queries {}: no query id in the file", file.string());
  std::sort(ids.begin(), ids.end());
  return ids;
}

TrainInputs LoadTrainInputs(const TrainStageOptions& options, bool need_pairs) {
  Workspace ws = Workspace::Open(options.workspace, options.check ? Workspace::Mode::kReadOnly : Workspace::Mode::kExisting);
  // Inputs: everything is checked before the first write (the split record).
  for (const auto& [rel, what, stage] : {std::tuple{layout::kGaussiansPly, "pretrained Gaussians", "carf_pretrain"},
                                         std::tuple{layout::kQueriesJson, "queries", "carf_import_masks"},
                                         std::tuple{layout::kMasksManifest, "pseudo masks", "carf_import_masks"}}) {
    if (!fs::exists(ws.Path(rel))) ThrowInput("{}: no {} ({}); run {} first", ws.root().string(), what, rel, stage);
  }
  if (need_pairs && !fs::exists(ws.Path(layout::kPairsTsv))) {
    ThrowInput("{}: no view pairs (pairs/pairs.tsv); run carf_mine_pairs first, or train with --views 1",
               ws.root().string());
  }
  auto encoder = text::TextEncoder::Load(text::ResolveTextModelDir(options.text_model_dir.string()));
  const std::vector<std::string> names = WorkspaceImageNames(ws);
  TestSplit split = ResolveTestSplit(ws, names, options.test_views_file, options.force);
  TrainDataOptions dopt;
  dopt.max_side = options.train.max_side;
  dopt.min_overlap = options.train.min_overlap;
  dopt.need_pairs = need_pairs;
  dopt.test_views = split.test_views;
  if (!options.hold_out_file.empty()) dopt.held_out_queries = ReadHeldOutIds(options.hold_out_file);
  TrainingData data = LoadTrainingData(ws, dopt, *encoder);
  nlohmann::json inputs = {{"gaussians", InputFingerprint(ws, layout::kGaussiansPly)},
                           {"queries", InputFingerprint(ws, layout::kQueriesJson)},
                           {"masks", MasksFingerprint(ws)},
                           {"pairs", need_pairs ? InputFingerprint(ws, layout::kPairsTsv) : "unused"},
                           {"text_model", encoder->Fingerprint()},
                           {"test_views", split.test_views}};
  if (!dopt.held_out_queries.empty()) inputs["held_out_queries"] = dopt.held_out_queries;  // absent: older records match
  return TrainInputs{std::move(ws), std::move(encoder), std::move(split), std::move(data), std::move(inputs)};
}

nlohmann::json BaseFieldInfo(const TrainInputs& in, const std::vector<size_t>& queries) {
  json list = json::array();
  for (size_t k : queries) {
    const TrainQuery& q = in.data.set.queries[k];
    list.push_back({{"id", q.id},
                    {"text", q.text},
                    {"object", in.data.set.objects[static_cast<size_t>(q.object)]},
                    {"num_masks", q.mask_views.size()},
                    {"num_pairs", q.pairs.size()}});
  }
  json info = {{"text_model", {{"fingerprint", in.encoder->Fingerprint()},
                               {"dir", in.encoder->model_dir().string()},
                               {"hidden_size", in.encoder->hidden_size()}}},
               {"queries", list},
               {"split", {{"test_views", in.split.test_views}, {"source", in.split.source}}},
               {"inputs", in.inputs}};
  // Phrasings kept from training, for carf_eval to score as unseen text.
  if (!in.data.held_out.empty()) {
    json held = json::array();
    for (const masks::Query& q : in.data.held_out) {
      held.push_back({{"id", q.id}, {"text", q.text}, {"object", q.object ? json(*q.object) : json()}});
    }
    info["held_out_queries"] = held;
  }
  return info;
}

namespace {

// What the inputs alone say about the run (the summary's counts).
TrainStageResult ResultOfInputs(const TrainInputs& in) {
  const TrainingData& data = in.data;
  TrainStageResult result;
  result.num_gaussians = data.gaussians.size();
  result.num_train_views = data.set.views.size();
  result.num_test_views = in.split.test_views.size();
  result.num_queries = data.set.queries.size();
  result.num_trained_queries = data.set.queries.size() - data.skipped_queries.size();
  result.num_masks = data.num_masks;
  result.num_pairs = data.num_pairs;
  result.skipped_queries = data.skipped_queries;
  result.unpaired_queries = data.unpaired_queries;
  result.field_dir = in.ws.Path(layout::kFieldDir);
  result.checkpoint_path = in.ws.Path(layout::kFieldCheckpoint);
  return result;
}

// Where training starts: a fresh state, or the checkpoint of the same flags
// and inputs (--resume), with the log rows of the runs before.
struct TrainStart {
  TrainerState state;
  TrainingLog history;
  json checkpoint_record;  // what the checkpoints of this run record: flags, inputs, arithmetic
  bool on_device = false;
};

TrainStart StartOrResume(const FieldLayout& layout, const json& flags, const json& inputs,
                         const TrainStageOptions& options, const Workspace& ws) {
  TrainStart start;
  // A resume must match everything but the step count, which may grow. The
  // arithmetic (the CPU's block count, or the GPU) is recorded, not matched:
  // a run resumed with another continues as that one rounds.
  json resumable = flags;
  resumable["training"].erase("steps");
  start.on_device = options.device == splat::RasterDevice::kCuda;
  if (start.on_device && (options.train.uses_votes() || options.train.ema_decay > 0)) {
    log::Warn("the vote terms and the weights' average run on the CPU only for now; training on the CPU");
    start.on_device = false;
  }
  const json match = {{"flags", resumable}, {"inputs", inputs}};
  auto cpu_arithmetic = [](const json& threads) { return json(fmt::format("cpu, {} threads", threads.dump())); };
  start.checkpoint_record = match;
  start.checkpoint_record["arithmetic"] =
      start.on_device ? json("cuda") : cpu_arithmetic(ThreadPool::Global().num_threads());
  if (!options.resume) {
    start.state = InitialTrainerState(layout, options.train.seed);
    return start;
  }
  json stored;
  start.state = ReadTrainerCheckpoint(ws.Path(layout::kFieldCheckpoint), match, layout.params.total(), &stored);
  // Checkpoints before the arithmetic record noted the CPU's thread count.
  const json before = stored.contains("arithmetic") ? stored["arithmetic"]
                      : stored.contains("threads") ? cpu_arithmetic(stored["threads"])
                                                   : json("unknown");
  if (before != start.checkpoint_record["arithmetic"]) {
    log::Info("resuming a checkpoint written with {} arithmetic on {}: the run continues with this one's rounding",
              before.is_string() ? before.get<std::string>() : before.dump(),
              start.checkpoint_record["arithmetic"].get<std::string>());
  }
  start.history = ResumeTrainingLog(ws.Path(layout::kFieldCheckpointLog), kLogHeader);
  log::Info("resuming from step {}", start.state.step);
  return start;
}

// The renders (captured weights for as many trained views as the budget
// holds) and the step of the chosen device.
StepRunner MakeRunner(const FieldLayout& layout, const TrainStageOptions& options, TrainingData& data,
                      bool on_device, TrainStageResult* result) {
  std::set<int> used;
  for (const TrainQuery& q : data.set.queries) used.insert(q.mask_views.begin(), q.mask_views.end());
  const std::vector<int> used_views(used.begin(), used.end());
  const size_t budget = on_device && options.cache_mb < 0 ? DeviceBudgetBytes() : CacheBudgetBytes(options.cache_mb);
  StepRunner runner = on_device ? MakeCudaRunner(layout, options.train, data, used_views, budget)
                                : MakeCpuRunner(layout, options.train, data, used_views, budget);
  result->cached_views = runner.cached_views;
  result->rasterised_views = used_views.size() - result->cached_views;
  result->cache_bytes = runner.cache_bytes;
  log::Info("renders{}: {} views from captured weights ({:.1f} MB), {} re-rasterised (budget {:.0f} MB)",
            on_device ? " on the GPU" : "", result->cached_views,
            static_cast<double>(result->cache_bytes) / 1048576.0, result->rasterised_views,
            static_cast<double>(budget) / 1048576.0);
  return runner;
}

// log.csv's rows and the run's loss, step by step.
class StepLog {
 public:
  StepLog(const TrainStageOptions& options, int64_t first_step, double loop_start, TrainingLog* history)
      : options_(options), first_step_(first_step), loop_start_(loop_start), history_(history) {}

  void Add(const StepReport& report, double run_seconds, TrainStageResult* result) {
    result->profile.Add(report.losses.profile);
    ++steps_since_row_;
    clipped_since_row_ += report.clipped;
    result->clipped_steps += report.clipped;
    recent_.push_back(report.losses.total);
    recent_sum_ += report.losses.total;
    if (recent_.size() > 100) {
      recent_sum_ -= recent_.front();
      recent_.pop_front();
    }
    if (report.step % options_.log_every != 0 && report.step != options_.train.steps) return;
    const double rate = static_cast<double>(report.step - first_step_) / std::max(run_seconds - loop_start_, 1e-9);
    history_->rows += fmt::format("{},{:.6f},{:.6f},{:.6f},{:.6f},{:.5f},{:.5f},{:.3f},{:.3f},{:.3f}\n", report.step,
                                  report.losses.total, report.losses.two_view, report.losses.contrastive, report.vote,
                                  report.tau, report.grad_norm,
                                  static_cast<double>(clipped_since_row_) / static_cast<double>(steps_since_row_),
                                  rate, history_->seconds_offset + run_seconds);
    clipped_since_row_ = steps_since_row_ = 0;
  }
  // The mean loss of the last 100 steps.
  double final_loss() const { return recent_.empty() ? 0.0 : recent_sum_ / static_cast<double>(recent_.size()); }

 private:
  const TrainStageOptions& options_;
  int64_t first_step_;
  double loop_start_;
  TrainingLog* history_;
  int64_t steps_since_row_ = 0, clipped_since_row_ = 0;
  std::deque<double> recent_;
  double recent_sum_ = 0;
};

// The field, its checkpoint and log into the staged field/; the record's results.
json WriteFieldOutputs(const fs::path& out, const TrainInputs& in, const TrainStageOptions& options,
                       const FieldConfig& config, const TextStats& text_stats, const TrainStart& start,
                       StepRunner& runner, const TrainStageResult& result) {
  const TrainingData& data = in.data;
  const TrainerState& state = start.state;
  FieldFiles field;
  field.config = config;
  field.num_gaussians = data.gaussians.size();
  field.params = state.average.empty() ? state.params : state.average;
  field.camera_stats = data.camera_stats;
  field.positions = data.positions;
  field.text_stats = text_stats;
  std::vector<size_t> all(data.set.queries.size());
  std::iota(all.begin(), all.end(), size_t{0});
  field.info = BaseFieldInfo(in, all);
  field.info["training"] = options.train.ToJson();
  field.info["steps"] = state.step;
  field.info["renders"] = {{"cached_views", result.cached_views}, {"rasterised_views", result.rasterised_views},
                           {"cache_bytes", result.cache_bytes}};
  if (runner.guard) runner.guard(&field);
  WriteField(out, field);
  WriteTrainerCheckpoint(out / "checkpoint" / "state.bin", state, start.checkpoint_record);
  WriteFileAtomic(out / "checkpoint" / "log.csv", std::string(kLogHeader) + start.history.rows);
  WriteFileAtomic(out / "log.csv", std::string(kLogHeader) + start.history.rows);

  json results = {{"steps", state.step},
                  {"final_loss", result.final_loss},
                  {"steps_per_second", result.steps_per_second},
                  {"num_gaussians", result.num_gaussians},
                  {"cached_views", result.cached_views},
                  {"rasterised_views", result.rasterised_views},
                  {"resumed_from", result.start_step},
                  {"clipped_steps", result.clipped_steps}};
  const StepProfile& p = result.profile;
  results["seconds_per_module"] = {
      {"gaussians_forward", p.gaussians_forward}, {"gaussians_backward", p.gaussians_backward},
      {"interaction_forward", p.interaction_forward}, {"interaction_backward", p.interaction_backward},
      {"render", p.render}, {"contrastive", p.contrastive}, {"text", p.text}, {"camera", p.camera},
      {"optimiser", p.optimiser}};
  return results;
}

// The stage once its inputs are loaded: decide, start or resume, train
// (checkpoints, stop, log), write and commit.
TrainStageResult TrainInWorkspace(TrainInputs& in, const TrainStageOptions& options, StageRun& run) {
  Workspace& ws = in.ws;
  TrainingData& data = in.data;
  FieldConfig config = options.model;
  config.text_hidden = in.encoder->hidden_size();
  const FieldLayout layout = FieldLayout::Build(config, data.gaussians.size());
  const TextStats text_stats = config.text_standardise ? TextStatsOf(data.set) : TextStats{};
  StandardiseWords(text_stats, &data.set);

  TrainStageResult result = ResultOfInputs(in);
  const json flags = {{"model", config.ToJson()}, {"training", options.train.ToJson()}};
  if (run.UpToDate(in.inputs, flags, ws.Path(layout::kFieldConfig), options.force || options.resume, options.check)) {
    result.skipped_up_to_date = true;
    const StageRecord rec = ws.Stage(kTrainStageName);
    result.final_step = rec.results.value("steps", int64_t{0});
    result.final_loss = rec.results.value("final_loss", 0.0);
    return result;
  }

  TrainStart start = StartOrResume(layout, flags, in.inputs, options, ws);
  TrainerState& state = start.state;
  result.start_step = state.step;
  StepRunner runner = MakeRunner(layout, options, data, start.on_device, &result);
  if (options.train.features_from_votes && state.step == 0) {
    FeaturesFromVotes(data.set.votes, layout.num_gaussians, layout.config.feature_dim, state.params.data() + layout.features);
  }
  auto save_checkpoint = [&] {
    runner.sync(&state);
    WriteTrainerCheckpoint(result.checkpoint_path, state, start.checkpoint_record);
    WriteFileAtomic(ws.Path(layout::kFieldCheckpointLog), std::string(kLogHeader) + start.history.rows);
    KillPoint("checkpoint.written");
  };
  const int64_t first_step = state.step;
  const double loop_start = run.Seconds();  // steps/s counts training steps only, not loading and capture
  StepLog step_log(options, first_step, loop_start, &start.history);
  auto train_step = [&] {
    StepReport report;
    try {
      report = runner.step(&state);
    } catch (const InputError&) {
      throw;
    } catch (const Error& e) {
      save_checkpoint();  // the state is the last good one: a failed step leaves it unchanged
      throw Error(fmt::format("{}; the last good state (step {}) is kept at {}", e.what(), state.step,
                              result.checkpoint_path.string()));  // recorded by RecordingFailure
    }
    const double run_seconds = run.Seconds();
    step_log.Add(report, run_seconds, &result);
    if (options.on_step) options.on_step(report, run_seconds);
  };
  result.interrupted = !RunTrainingLoop({options.train.steps, options.checkpoint_every, options.stop_requested},
                                        [&] { return state.step; }, train_step, save_checkpoint);
  runner.sync(&state);
  result.final_step = state.step;
  result.seconds = run.Seconds();
  result.steps_per_second = static_cast<double>(state.step - first_step) / std::max(result.seconds - loop_start, 1e-9);
  result.final_loss = step_log.final_loss();
  if (result.interrupted) return result;

  const json results = WriteFieldOutputs(run.Staged(layout::kFieldDir), in, options, config, text_stats, start,
                                         runner, result);
  result.seconds = run.Commit({layout::kFieldDir}, flags, in.inputs, results);
  return result;
}

}  // namespace

TrainStageResult RunTrainStage(const TrainStageOptions& options) {
  if (options.method == TrainMethod::kLift) return RunLiftStage(options);
  const auto start = std::chrono::steady_clock::now();
  options.train.Check();
  if (options.checkpoint_every < 0 || options.log_every < 1) ThrowInput("bad --checkpoint-every or --log-every");
  TrainInputs in = LoadTrainInputs(options, /*need_pairs=*/options.train.views > 1);
  StageRun run(in.ws, kTrainStageName, start);
  return RecordingFailure(in.ws, kTrainStageName, [&] { return TrainInWorkspace(in, options, run); });
}

std::string FormatTrainSummary(const TrainStageResult& r) {
  if (r.method == TrainMethod::kLift) {
    if (r.skipped_up_to_date) return "train: the lift is up to date; --force recomputes it\n";
    return fmt::format(
        "train: lift of {} of {} queries onto {} Gaussians over {} train views ({} test held out), {:.1f} s\n"
        "  field: {}\n",
        r.num_trained_queries, r.num_queries, r.num_gaussians, r.num_train_views, r.num_test_views, r.seconds,
        r.field_dir.string());
  }
  if (r.skipped_up_to_date) {
    return fmt::format("train: up to date ({} steps, final loss {:.4f}); --force retrains\n", r.final_step, r.final_loss);
  }
  if (r.interrupted) {
    return fmt::format("train: interrupted at step {}; checkpoint saved to {} (continue with --resume)\n",
                       r.final_step, r.checkpoint_path.string());
  }
  std::string s = fmt::format(
      "train: {} steps (from {}), {} Gaussians, {} of {} queries on {} train views ({} test held out), "
      "{:.2f} steps/s, final loss {:.4f}, {:.1f} s ({:.0f}% of the steps clipped)\n",
      r.final_step, r.start_step, r.num_gaussians, r.num_trained_queries, r.num_queries, r.num_train_views,
      r.num_test_views, r.steps_per_second, r.final_loss, r.seconds,
      100.0 * static_cast<double>(r.clipped_steps) / static_cast<double>(std::max<int64_t>(1, r.final_step - r.start_step)));
  s += fmt::format("  renders: {} views from captured weights ({:.1f} MB), {} re-rasterised\n", r.cached_views,
                   static_cast<double>(r.cache_bytes) / 1048576.0, r.rasterised_views);
  const StepProfile& p = r.profile;
  const double t = std::max(p.total(), 1e-12);
  s += fmt::format(
      "  time per step: Gaussian MLPs {:.0f}% + {:.0f}% (fwd + bwd), interaction {:.0f}% + {:.0f}%, renders+BCE {:.0f}%, "
      "contrastive {:.0f}%, text {:.0f}%, camera {:.0f}%, optimiser {:.0f}%\n",
      100 * p.gaussians_forward / t, 100 * p.gaussians_backward / t, 100 * p.interaction_forward / t,
      100 * p.interaction_backward / t, 100 * p.render / t, 100 * p.contrastive / t, 100 * p.text / t,
      100 * p.camera / t, 100 * p.optimiser / t);
  s += fmt::format("  field: {}\n", r.field_dir.string());
  return s;
}

}  // namespace carf::refer
