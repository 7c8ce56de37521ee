// The Slurm executor (docs/cluster.md): every planned stage becomes one batch
// job running the stage's own executable, chained to the jobs of its
// previous stage with --dependency=afterok (a failed job cancels the rest of
// the chain), training stages with a GPU. The jobs are recorded in
// WS/slurm/jobs.json, so that a rerun knows whether a chain is still queued,
// and --wait follows them with the same display as a local run: each job's
// log is passed through in plan order as it is written.
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <random>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/progress.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/pipelines/executor.h"
#include "carf/pipelines/process.h"
#include "slurm_client.h"

namespace carf::pipelines {

namespace {

using slurm::Client;
using slurm::JobState;
using slurm::Join;
using slurm::ShellQuote;

struct Job {
  std::string stage, id, why, label;  // label: "5/7 train", as the local run shows it
  std::vector<std::string> after;     // stages it waits for
  std::vector<std::string> check_args;  // the stage's executable and arguments, + --check
  fs::path log;
  int gpus = 0;
};

fs::path SlurmDir(const PipelineOptions& o) { return o.workspace / "slurm"; }
fs::path JobsFile(const PipelineOptions& o) { return SlurmDir(o) / "jobs.json"; }

double PollSeconds() {
  const char* env = std::getenv("CARF_SLURM_POLL_SECONDS");
  const double s = env ? std::atof(env) : 5.0;
  return s > 0.05 ? s : 5.0;
}

void Sleep(double seconds) { std::this_thread::sleep_for(std::chrono::duration<double>(seconds)); }


// --slurm-opt values, each split at spaces ("--time=02:00:00 --qos=long" is two options).
std::vector<std::string> UserOptions(const PipelineOptions& o) {
  std::vector<std::string> out;
  for (const std::string& opt : o.slurm_opts) {
    const std::vector<std::string> words = SplitWords(opt);
    out.insert(out.end(), words.begin(), words.end());
  }
  return out;
}

std::vector<std::string> SiteOptions(const PipelineOptions& o) {
  std::vector<std::string> a;
  if (!o.partition.empty()) a.push_back("--partition=" + o.partition);
  const std::vector<std::string> user = UserOptions(o);
  a.insert(a.end(), user.begin(), user.end());
  return a;
}

void WriteJobs(const PipelineOptions& o, const std::vector<Job>& jobs) {
  nlohmann::json list = nlohmann::json::array();
  for (const Job& j : jobs) {
    list.push_back({{"stage", j.stage}, {"job_id", j.id}, {"why", j.why}, {"label", j.label}, {"after", j.after},
                    {"check", j.check_args}, {"log", j.log.string()}, {"gpus", j.gpus}});
  }
  const nlohmann::json doc = {{"executor", "slurm"}, {"submitted_at", UtcNowIso8601()}, {"jobs", list}};
  WriteFileAtomic(JobsFile(o), doc.dump(2) + "\n");
}

std::vector<Job> ReadJobs(const fs::path& file) {
  const nlohmann::json doc = ReadJsonFile(file);
  std::vector<Job> jobs;
  try {
    for (const nlohmann::json& j : doc.at("jobs")) {
      jobs.push_back({j.at("stage").get<std::string>(), j.at("job_id").get<std::string>(), j.value("why", ""),
                      j.value("label", ""), j.value("after", std::vector<std::string>{}),
                      j.value("check", std::vector<std::string>{}), j.value("log", ""), j.value("gpus", 0)});
    }
  } catch (const nlohmann::json::exception& e) {
    ThrowInput("{}: not a job list written by carf_pipeline ({})", file.string(), e.what());
  }
  return jobs;
}

// The job's batch script: the stage as the local executor runs it, resuming
// an interrupted training from its checkpoint.
std::string StageScript(const PlanEntry& e, const Job& job, const PipelineOptions& o, const std::string& start_unix) {
  std::string cmd = ShellQuote((o.bin_dir / e.node.executable).string());
  for (const std::string& a : e.node.args) cmd += " " + ShellQuote(a);
  std::string s = "#!/bin/sh\n# Written by carf_pipeline --executor slurm: stage " + e.node.name + " of " +
                  o.workspace.string() + ".\n";
  s += fmt::format("export {}={}\nexport {}={}\n", kPipelineStageEnv, ShellQuote(job.label), kPipelineStartEnv, ShellQuote(start_unix));
  s += fmt::format("echo \"== [{}] {}: {}; job $SLURM_JOB_ID on $(hostname)\"\n", job.label.substr(0, job.label.find(' ')),
                   e.node.name, e.why);
  const std::string checkpoint = CheckpointOf(e.node.name);
  if (!checkpoint.empty() && e.why != "forced (--force)") {
    s += "if [ -f " + ShellQuote((o.workspace / checkpoint).string()) + " ]; then\n  " + cmd + " --resume\n";
    s += "  code=$?\n  [ \"$code\" -ne 2 ] && exit \"$code\"\n";
    s += "  echo 'pipeline: the checkpoint does not match this training (see above); training afresh'\nfi\n";
  }
  return s + "exec " + cmd + "\n";
}

std::string RandomToken() {
  std::random_device rd;
  return fmt::format("{:08x}{:08x}", rd(), rd());
}

// A job that must see the workspace and the executables before a chain is
// submitted: a workspace on a node-local disk would fail only when the first
// stage's job starts, possibly hours later.
void Probe(const Client& client, const PipelineOptions& o, const std::vector<PlanEntry>& plan) {
  const std::string token = RandomToken();
  const fs::path mark = SlurmDir(o) / ("probe-" + token), reply = SlurmDir(o) / ("probe-" + token + ".reply");
  const fs::path script = SlurmDir(o) / "probe.sh";
  WriteFileAtomic(mark, token + "\n");
  std::string s = "#!/bin/sh\n# Written by carf_pipeline --executor slurm: can the nodes see the workspace and the executables?\n";
  s += "[ \"$(cat " + ShellQuote(mark.string()) + " 2>/dev/null)\" = " + ShellQuote(token) + " ] || exit 3\n";
  for (const PlanEntry& e : plan) {
    if (e.action == PlanAction::kRun) s += "[ -x " + ShellQuote((o.bin_dir / e.node.executable).string()) + " ] || exit 4\n";
  }
  s += "hostname > " + ShellQuote(reply.string()) + "\n";
  WriteFileAtomic(script, s);
  std::vector<std::string> args = {"--job-name=carf-probe", "--output=/dev/null", "--chdir=/tmp"};
  const std::vector<std::string> site = SiteOptions(o);
  args.insert(args.end(), site.begin(), site.end());
  args.push_back("--time=5");  // after the user's options: a short job is scheduled soonest
  args.push_back(script.string());
  const auto t0 = std::chrono::steady_clock::now();
  const std::string id = client.Submit(args, "probe");
  JobState state{"PENDING", "", "", 0};
  while (true) {
    const auto states = client.States({id});
    const auto it = states.find(id);
    if (it == states.end() || slurm::IsFinished(it->second.state)) {
      if (it != states.end()) state = it->second;
      break;
    }
    state = it->second;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > o.probe_timeout_s) {
      client.Cancel({id});
      fs::remove(mark);
      ThrowError("the probe job {} did not run within {:.0f} s ({} {}): the cluster is busy; give a larger --probe-timeout, "
                 "or --skip-probe",
                 id, o.probe_timeout_s, state.state, state.reason);
    }
    Sleep(0.5);
  }
  const bool answered = fs::is_regular_file(reply);
  const std::string node = answered ? ReadFile(reply) : "";
  const int code = answered ? 0 : client.ExitCode(id);
  std::error_code ec;
  fs::remove(mark, ec);
  fs::remove(reply, ec);
  if (answered) {
    std::cout << fmt::format("pipeline: the workspace is visible from {} (probe job {})\n", node.substr(0, node.find('\n')), id);
    return;
  }
  if (code == 3) {
    ThrowInput("workspace {} is not visible from the cluster's nodes (probe job {} on {} could not read it): put it on a "
               "filesystem every node mounts",
               o.workspace.string(), id, state.node.empty() ? "a node" : state.node);
  }
  if (code == 4) {
    ThrowInput("the stage executables in {} are not visible from the cluster's nodes (probe job {} on {}): install them on a "
               "filesystem every node mounts",
               o.bin_dir.string(), id, state.node.empty() ? "a node" : state.node);
  }
  ThrowError("the probe job {} ended {} (exit {}) without an answer; see scontrol show job {}", id, state.state, code, id);
}

// Appends what `log` holds past `offset` to stdout; the new offset.
uint64_t Stream(const fs::path& log, uint64_t offset) {
  std::ifstream in(log, std::ios::binary);
  if (!in) return offset;
  in.seekg(static_cast<std::streamoff>(offset));
  std::string chunk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::cout << chunk << std::flush;
  return offset + chunk.size();
}

class SlurmExecutor final : public Executor {
 public:
  std::string Name() const override { return "slurm"; }

  void CheckUsable(const PipelineOptions& o) override {
    client_ = Client::FromPath();
    if (o.gpus_per_stage < 0) ThrowInput("--gpus-per-stage must be 0 or more, got {}", o.gpus_per_stage);
    if (o.cpus_per_stage < 0) ThrowInput("--cpus-per-stage must be 0 or more, got {}", o.cpus_per_stage);
    if (!fs::is_regular_file(JobsFile(o))) return;
    std::vector<Job> jobs = ReadJobs(JobsFile(o));
    std::vector<std::string> ids;
    for (const Job& j : jobs) ids.push_back(j.id);
    const auto states = client_.States(ids);
    std::vector<std::string> active;
    for (const Job& j : jobs) {
      const auto it = states.find(j.id);
      if (it != states.end() && !slurm::IsFinished(it->second.state)) active.push_back(j.stage + " " + j.id + " " + it->second.state);
    }
    if (active.empty()) return;
    if (!o.wait) {
      ThrowInput("workspace {} has jobs of an earlier submission still queued or running ({}); follow them with --wait, or "
                 "cancel them with scancel {}",
                 o.workspace.string(), Join(active, ", "), Join(ids, " "));
    }
    earlier_ = std::move(jobs);
  }

  bool FollowsEarlierJobs() const override { return !earlier_.empty(); }

  ExecuteResult Execute(const std::vector<PlanEntry>& plan, const PipelineOptions& o, std::vector<StageOutcome>* outcomes) override {
    if (!earlier_.empty()) {
      std::cout << fmt::format("pipeline: following the jobs already submitted for {}\n", o.workspace.string());
      return Follow(earlier_, outcomes);
    }
    std::vector<Job> jobs;
    for (const PlanEntry& e : plan) {
      if (e.action != PlanAction::kRun) outcomes->push_back({e.node.name, e.action == PlanAction::kSkip ? "skipped (up to date)" : e.why, 0, ""});
    }
    size_t total = 0;
    for (const PlanEntry& e : plan) total += e.action == PlanAction::kRun;
    if (total == 0) return {};
    // The chain's scripts and logs live in the workspace, which must exist first.
    if (!fs::is_regular_file(o.workspace / layout::kManifest)) Workspace::Open(o.workspace, Workspace::Mode::kCreate);
    fs::create_directories(SlurmDir(o));
    if (!o.skip_probe) Probe(client_, o, plan);
    const char* start_env = std::getenv(kPipelineStartEnv);
    const std::string start_unix = start_env ? start_env : "";
    std::map<std::string, std::string> id_of;
    for (const PlanEntry& e : plan) {
      if (e.action != PlanAction::kRun) continue;
      Job job;
      job.stage = e.node.name;
      job.why = e.why;
      job.label = fmt::format("{}/{} {}", jobs.size() + 1, total, e.node.name);
      // One chain in plan order, not a graph: the stages write one workspace,
      // whose lock one stage at a time holds (siblings such as pretrain and
      // import_masks would refuse each other).
      if (!jobs.empty()) job.after = {jobs.back().stage};
      job.gpus = IsTrainingStage(e.node.name) ? o.gpus_per_stage : 0;
      job.check_args = {(o.bin_dir / e.node.executable).string()};
      job.check_args.insert(job.check_args.end(), e.node.args.begin(), e.node.args.end());
      job.check_args.push_back("--check");
      const fs::path script = SlurmDir(o) / (e.node.name + ".sh");
      WriteFileAtomic(script, StageScript(e, job, o, start_unix));
      std::vector<std::string> args = {"--job-name=carf-" + e.node.name + "-" + o.workspace.filename().string(),
                                       "--output=" + (SlurmDir(o) / (e.node.name + "-%j.log")).string(),
                                       "--chdir=" + o.workspace.string(), "--kill-on-invalid-dep=yes"};
      std::vector<std::string> after_ids;
      for (const std::string& up : job.after) after_ids.push_back(id_of.at(up));
      if (!after_ids.empty()) args.push_back("--dependency=afterok:" + Join(after_ids, ":"));
      if (o.cpus_per_stage > 0) args.push_back("--cpus-per-task=" + std::to_string(o.cpus_per_stage));
      if (job.gpus > 0) args.push_back("--gres=gpu:" + std::to_string(job.gpus));
      const std::vector<std::string> site = SiteOptions(o);
      args.insert(args.end(), site.begin(), site.end());
      args.push_back(script.string());
      try {
        job.id = client_.Submit(args, e.node.name);
      } catch (const Error&) {
        // Half a chain is worse than none: its head would run alone.
        std::vector<std::string> submitted;
        for (const Job& j : jobs) submitted.push_back(j.id);
        client_.Cancel(submitted);
        throw;
      }
      id_of[e.node.name] = job.id;
      job.log = SlurmDir(o) / fmt::format("{}-{}.log", e.node.name, job.id);
      jobs.push_back(job);
      WriteJobs(o, jobs);  // after each job: a pipeline killed here still leaves a record of what is queued
    }
    std::cout << fmt::format("{:<14} {:>8}  {:<22} {:>4}  {}\n", "stage", "job", "after", "gpus", "log");
    for (const Job& j : jobs) {
      std::vector<std::string> after;
      for (const std::string& up : j.after) after.push_back(up + " " + id_of.at(up));
      std::cout << fmt::format("{:<14} {:>8}  {:<22} {:>4}  {}\n", j.stage, j.id, after.empty() ? "-" : Join(after, ", "), j.gpus,
                               j.log.string());
    }
    if (o.wait) return Follow(jobs, outcomes);
    std::vector<std::string> ids;
    for (const Job& j : jobs) {
      ids.push_back(j.id);
      outcomes->push_back({j.stage, "submitted as job " + j.id, 0, j.log.string()});
    }
    std::cout << fmt::format("pipeline: {} jobs submitted; follow them with squeue -j {}, or rerun with --wait\n", jobs.size(),
                             Join(ids, ","));
    return {};
  }

 private:
  // Waits for every job to end, passing their logs through in plan order.
  ExecuteResult Follow(const std::vector<Job>& jobs, std::vector<StageOutcome>* outcomes) const {
    std::vector<std::string> ids;
    for (const Job& j : jobs) ids.push_back(j.id);
    std::map<std::string, JobState> last;
    std::map<std::string, bool> forgotten;
    size_t cursor = 0;
    uint64_t offset = 0;
    while (true) {
      const auto states = client_.States(ids);
      bool all_done = true;
      for (const Job& j : jobs) {
        const auto it = states.find(j.id);
        if (it != states.end()) {
          last[j.id] = it->second;
        } else {
          forgotten[j.id] = true;  // ended long enough ago for the controller to drop it
        }
        all_done &= forgotten[j.id] || slurm::IsFinished(last[j.id].state);
      }
      while (cursor < jobs.size()) {
        const Job& j = jobs[cursor];
        const bool done = forgotten[j.id] || slurm::IsFinished(last[j.id].state);
        if (!done && (last[j.id].state.empty() || last[j.id].state == "PENDING")) break;
        offset = Stream(j.log, offset);
        if (!done) break;
        ++cursor;
        offset = 0;
      }
      if (all_done) break;
      Sleep(PollSeconds());
    }
    ExecuteResult result;
    for (const Job& j : jobs) {
      const JobState& s = last[j.id];
      std::string state = s.state;
      if (forgotten[j.id] && state.empty()) {
        // Long gone from the controller: the stage's own record says whether it ran.
        const ProcessResult r = RunProcess(j.check_args.front(), {j.check_args.begin() + 1, j.check_args.end()}, true);
        state = r.exit_code == 0 ? "COMPLETED" : "FAILED";
      }
      const std::string where = fmt::format("job {}{}", j.id, s.node.empty() || s.node == "(null)" ? "" : " on " + s.node);
      if (state == "COMPLETED") {
        outcomes->push_back({j.stage, "ran (" + where + ")", s.seconds, j.log.string()});
      } else if (state == "CANCELLED" && s.reason == "DependencyNeverSatisfied") {
        outcomes->push_back({j.stage, "not run: a job it needs failed (" + where + " cancelled)", 0, ""});
      } else {
        const int code = client_.ExitCode(j.id);
        const std::string what = state == "CANCELLED" ? fmt::format("cancelled ({})", where)
                                                       : fmt::format("failed ({}: {}{})", where, state,
                                                                     code >= 0 ? fmt::format(", exit {}", code) : "");
        outcomes->push_back({j.stage, what, s.seconds, j.log.string()});
        if (result.exit_code == 0) {
          result.exit_code = code == 2 ? 2 : 1;
          result.failure = fmt::format("stage {} {}, log {}; the stages before it are kept, rerun to continue", j.stage, what,
                                       j.log.string());
        }
      }
    }
    return result;
  }

  Client client_;
  std::vector<Job> earlier_;  // a chain of an earlier submission still queued or running
};

}  // namespace

std::unique_ptr<Executor> MakeSlurmExecutor() { return std::make_unique<SlurmExecutor>(); }

}  // namespace carf::pipelines
