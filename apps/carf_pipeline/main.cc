// carf_pipeline: photos and queries to a trained referring field, its renders
// and its report, one stage executable at a time over a resumable workspace
// (docs/pipeline.md), on this machine or as Slurm jobs (docs/cluster.md).
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "carf/core/app.h"
#include "carf/pipelines/cli_options.h"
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
    carf::pipelines::AddStageOptions(app, o, &quiet, &verbose);
    app.add_option("--from", o.from, "First stage to consider");
    app.add_option("--to", o.to, "Last stage to consider");
    app.add_option("--force", o.force, "Rerun this stage even when up to date (repeatable)");
    app.add_flag("--dry-run", o.dry_run, "Print the plan and stop");
    carf::pipelines::AddClusterOptions(app, o);
    int exit_code = 0;
    if (!carf::pipelines::ParseCommandLineWithSlurmOptions(app, argc, argv, &exit_code)) return exit_code;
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
