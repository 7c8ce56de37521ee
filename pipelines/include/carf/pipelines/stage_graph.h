// The pipeline's stages as values (docs/pipeline.md): each node names its
// executable, the arguments the pipeline's options give it, what it reads
// and writes in the workspace, and the nodes upstream of it.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace carf::pipelines {

namespace fs = std::filesystem;

struct PipelineOptions {
  fs::path images_dir;
  fs::path queries_file;      // empty only with Ref-LERF masks (they define the queries)
  fs::path masks_dir;         // empty: IMAGES_DIR/../masks when it exists
  fs::path workspace;         // empty: IMAGES_DIR/../carf_workspace
  fs::path colmap_workspace;  // import this COLMAP project instead of running SfM
  fs::path test_views_file, ground_truth;
  std::string preset = "quick";  // quick | paper
  std::string device = "auto";
  bool single_camera = false;
  std::string from, to;             // stage names; empty: the first / the last
  std::vector<std::string> force;   // stages to rerun even when up to date
  // "STAGE=ARGS": extra arguments of one stage's executable, split at spaces
  // (e.g. "train=--steps 1000 --views 3"); they enter its --check as well.
  std::vector<std::string> stage_args;
  bool dry_run = false;
  int verbosity = 0;                // -1 quiet, 1 verbose: passed on to every stage
  fs::path bin_dir;                 // where the stage executables are; empty: beside this program

  // Where the stages run (executor.h, docs/cluster.md).
  std::string executor = "local";   // local | slurm
  std::string partition;            // slurm: sbatch --partition
  int gpus_per_stage = 1;           // slurm: GPUs of each training stage's job (0: none)
  int cpus_per_stage = 0;           // slurm: --cpus-per-task of every job (0: the cluster's default)
  std::vector<std::string> slurm_opts;  // slurm: extra sbatch options, each split at spaces
  bool wait = false;                // slurm: follow the jobs to the end instead of returning
  double probe_timeout_s = 300;     // slurm: how long the shared-filesystem probe job may take
  bool skip_probe = false;          // slurm: submit without the probe
};

struct StageNode {
  std::string name;        // "sfm", "pretrain", ...
  std::string executable;  // "carf_sfm"
  std::vector<std::string> args;
  std::vector<std::string> upstream;  // names of the nodes whose outputs it reads
  std::string reads, writes;          // for the plan and the docs
  bool checkable = true;              // takes --check
};

// The resolved defaults (workspace, masks folder) of `options`.
PipelineOptions ResolveDefaults(PipelineOptions options);

// InputError on bad paths, a folder without images, a malformed or empty
// queries file, masks whose structure the importer would refuse (e.g. an
// unknown query id), an unknown stage name, a bad preset.
std::vector<StageNode> BuildStageGraph(const PipelineOptions& options);

// The words of an option value that holds several ("--steps 1000 --views 3"
// of --stage-args, "--time=1:00:00 --qos=long" of --slurm-opt), split at spaces.
std::vector<std::string> SplitWords(const std::string& text);

const std::vector<std::string>& StageNames();  // in order
std::string StageNameList();                   // "sfm, pretrain, ...": for messages

}  // namespace carf::pipelines
