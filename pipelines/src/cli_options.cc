#include "carf/pipelines/cli_options.h"

#include "carf/core/app.h"

namespace carf::pipelines {

void AddStageOptions(CLI::App& app, PipelineOptions& o, bool* quiet, bool* verbose) {
  app.add_option("--preset", o.preset, "quick or paper")->check(CLI::IsMember({"quick", "paper"}))->capture_default_str();
  app.add_option("--device", o.device, "cpu, cuda or auto")->capture_default_str();
  app.add_flag("--single-camera", o.single_camera, "SfM: one camera shared by all photos");
  app.add_option("--stage-args", o.stage_args, "Extra arguments of one stage: STAGE=ARGS, e.g. 'train=--steps 1000' (repeatable)");
  app.add_flag("-q,--quiet", *quiet, "Stages log warnings and errors only");
  app.add_flag("-v,--verbose", *verbose, "Stages log debug messages");
}

void AddClusterOptions(CLI::App& app, PipelineOptions& o) {
  const char* group = "Cluster (docs/cluster.md)";
  app.add_option("--executor", o.executor, "Where the stages run: local, or slurm (one sbatch job per stage, chained)")
      ->capture_default_str()
      ->group(group);
  app.add_option("--partition", o.partition, "slurm: the partition of every job")->group(group);
  app.add_option("--gpus-per-stage", o.gpus_per_stage, "slurm: GPUs of each training stage's job (0: none)")
      ->capture_default_str()
      ->group(group);
  app.add_option("--cpus-per-stage", o.cpus_per_stage, "slurm: --cpus-per-task of every job (0: the cluster's default)")
      ->capture_default_str()
      ->group(group);
  app.add_option("--slurm-opt", o.slurm_opts, "slurm: more sbatch options, e.g. --slurm-opt --time=02:00:00 (repeatable)")
      ->group(group);
  app.add_flag("--wait", o.wait, "slurm: follow the jobs to their end (also those of an earlier submission)")->group(group);
  app.add_option("--probe-timeout", o.probe_timeout_s, "slurm: seconds the shared-filesystem probe job may take")
      ->capture_default_str()
      ->group(group);
  app.add_flag("--skip-probe", o.skip_probe, "slurm: submit without first checking that the nodes see the workspace")
      ->group(group);
}

bool ParseCommandLineWithSlurmOptions(CLI::App& app, int argc, char** argv, int* exit_code) {
  std::vector<std::string> args;
  for (int i = 0; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--slurm-opt" && i + 1 < argc) {
      args.push_back(a + "=" + argv[++i]);
    } else {
      args.push_back(a);
    }
  }
  std::vector<char*> joined;
  for (std::string& a : args) joined.push_back(a.data());
  return ParseCommandLine(app, static_cast<int>(joined.size()), joined.data(), exit_code);
}

}  // namespace carf::pipelines
