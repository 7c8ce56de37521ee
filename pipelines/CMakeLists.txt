# The stage graph of carf_pipeline (docs/pipeline.md): nodes that name the
# executables users run alone; planning asks each stage's own --check.
carf_add_library(NAME pipelines
  SOURCES src/stage_graph.cc src/process.cc src/plan.cc src/run_pipeline.cc src/local_executor.cc
          src/slurm_client.cc src/slurm_executor.cc src/batch.cc src/cli_options.cc
  DEPS carf::core carf::masks nlohmann_json::nlohmann_json CLI11::CLI11)
