// carf_batch: many scenes through carf_pipeline, on this machine as a bounded
// queue or as one Slurm job chain per scene, with one table of all of them
// at the end (docs/cluster.md).
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "carf/core/app.h"
#include "carf/pipelines/batch.h"
#include "carf/pipelines/cli_options.h"

int main(int argc, char** argv) {
  return carf::RunApp("carf_batch", [&]() -> int {
    CLI::App app{"Run carf_pipeline on every scene of a table (images<TAB>queries<TAB>workspace[<TAB>masks[<TAB>ground_truth"
                 "[<TAB>test_views]]] per line) and print one table of all scenes' stages and test mIoU."};
    carf::pipelines::BatchOptions o;
    std::string table, json, logs;
    bool quiet = false, verbose = false;
    app.add_option("scenes", table, "The scenes table (TSV; '-' for an optional column left out; paths relative to it)")->required();
    app.add_option("--max-parallel", o.max_parallel, "local: scenes at once (they share the cores); slurm: all at once")
        ->capture_default_str();
    app.add_option("--json", json, "Summary JSON (default: <table>_summary.json beside the table)");
    app.add_option("--logs", logs, "Folder of one log per scene (default: <table>_logs/ beside the table)");
    carf::pipelines::AddStageOptions(app, o.pipeline, &quiet, &verbose);
    app.add_option("--from", o.pipeline.from, "First stage to consider, in every scene");
    app.add_option("--to", o.pipeline.to, "Last stage to consider, in every scene");
    carf::pipelines::AddClusterOptions(app, o.pipeline);
    int exit_code = 0;
    if (!carf::pipelines::ParseCommandLineWithSlurmOptions(app, argc, argv, &exit_code)) return exit_code;
    o.table = table;
    o.json = json;
    o.logs = logs;
    o.pipeline.verbosity = quiet ? -1 : verbose ? 1 : 0;
    return carf::pipelines::RunBatch(o);
  });
}
