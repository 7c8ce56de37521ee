carf_add_library(NAME pairs
  SOURCES src/covisibility_graph.cc src/covisibility_index.cc src/model_covisibility.cc
          src/database_covisibility.cc src/pair_mining.cc src/pairs_io.cc
          src/synthetic_tracks.cc src/mine_pairs_stage.cc
  DEPS carf::core carf::colmap)

# Benchmark of the covisibility index (scripts/bench_pairs.sh runs it).
carf_add_app(NAME carf_bench_pairs SOURCES bench/bench_pairs.cc DEPS carf::pairs CLI11::CLI11)
