// carf_pipeline: photos and queries to a trained referring field, its renders
// and its report, one stage executable at a time over a resumable workspace
// (docs/pipeline.md).
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "carf/core/app.h"
#include "carf/pipelines/pipeline.h"

int main(int argc, char** argv) {
  return carf::RunApp("carf_pipeline", [&]() -> int {
    CLI::App app{"Run the CaRF stages end to end: sfm -> pretrain -> import_masks -> mine_pairs -> train -> render -> eval. "
                 "Each stage is skipped when its workspace record is up to date."};
    carf::pipelines::PipelineOptions o;
    std::string images, queries, masks, ws, colmap, test_views, gt;
    bool quiet = false, verbose = false;
    app.add_option("images", images, "Folder of photos")->required();
    app.add_option("queries", queries, "queries.txt: id<TAB>text[<TAB>object] per line (none with Ref-LERF masks, which bring their own)");
    app.add_option("--masks", masks, "Pseudo masks in any layout carf_import_masks takes (default: masks/ beside the images)");
    app.add_option("-w,--workspace", ws, "Workspace folder (default: carf_workspace/ beside the images)");
    app.add_option("--colmap-workspace", colmap, "Import this COLMAP project instead of running SfM");
    app.add_option("--test-views", test_views, "Held-out image names, one a line");
    app.add_option("--ground-truth", gt, "Ground-truth masks: adds the eval stage and its report");
    app.add_option("--preset", o.preset, "quick or paper")->check(CLI::IsMember({"quick", "paper"}))->capture_default_str();
    app.add_option("--device", o.device, "cpu, cuda or auto")->capture_default_str();
    app.add_flag("--single-camera", o.single_camera, "SfM: one camera shared by all photos");
    app.add_option("--from", o.from, "First stage to consider");
    app.add_option("--to", o.to, "Last stage to consider");
    app.add_option("--force", o.force, "Rerun this stage even when up to date (repeatable)");
    app.add_option("--stage-args", o.stage_args, "Extra arguments of one stage: STAGE=ARGS, e.g. 'train=--steps 1000' (repeatable)");
    app.add_flag("--dry-run", o.dry_run, "Print the plan and stop");
    auto* cluster = "Cluster (docs/cluster.md)";
    app.add_option("--executor", o.executor, "Where the stages run: local, or slurm (one sbatch job per stage, chained)")
        ->capture_default_str()->group(cluster);
    app.add_option("--partition", o.partition, "slurm: the partition of every job")->group(cluster);
    app.add_option("--gpus-per-stage", o.gpus_per_stage, "slurm: GPUs of each training stage's job (0: none)")
        ->capture_default_str()->group(cluster);
    app.add_option("--cpus-per-stage", o.cpus_per_stage, "slurm: --cpus-per-task of every job (0: the cluster's default)")
        ->capture_default_str()->group(cluster);
    app.add_option("--slurm-opt", o.slurm_opts, "slurm: more sbatch options, e.g. '--time=02:00:00' (repeatable)")->group(cluster);
    app.add_flag("--wait", o.wait, "slurm: follow the jobs to their end (also those of an earlier submission)")->group(cluster);
    app.add_option("--probe-timeout", o.probe_timeout_s, "slurm: seconds the shared-filesystem probe job may take")
        ->capture_default_str()->group(cluster);
    app.add_flag("--skip-probe", o.skip_probe, "slurm: submit without first checking that the nodes see the workspace")
        ->group(cluster);
    app.add_flag("-q,--quiet", quiet, "Stages log warnings and errors only");
    app.add_flag("-v,--verbose", verbose, "Stages log debug messages");
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    o.images_dir = images;
    o.queries_file = queries;
    o.masks_dir = masks;
    o.workspace = ws;
    o.colmap_workspace = colmap;
    o.test_views_file = test_views;
    o.ground_truth = gt;
    o.verbosity = quiet ? -1 : verbose ? 1 : 0;
    return carf::pipelines::RunPipeline(o);
  });
}
