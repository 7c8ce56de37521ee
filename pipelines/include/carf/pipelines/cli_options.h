// The command-line options carf_pipeline and carf_batch share: what every
// scene's pipeline runs with, and where (docs/cluster.md).
#pragma once

#include <CLI/CLI.hpp>

#include "carf/pipelines/stage_graph.h"

namespace carf::pipelines {

// --preset, --device, --single-camera, --stage-args, -q/-v.
void AddStageOptions(CLI::App& app, PipelineOptions& o, bool* quiet, bool* verbose);

// --executor and the Slurm options (--partition, --gpus-per-stage, ...).
void AddClusterOptions(CLI::App& app, PipelineOptions& o);

// carf::ParseCommandLine after reading "--slurm-opt --time=1:00:00" as
// "--slurm-opt=--time=1:00:00": an sbatch option as the value would
// otherwise be read as one of ours.
bool ParseCommandLineWithSlurmOptions(CLI::App& app, int argc, char** argv, int* exit_code);

}  // namespace carf::pipelines
