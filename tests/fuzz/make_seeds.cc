// fuzz_make_seeds OUT_DIR: writes the seed corpus of every fuzz target,
// OUT_DIR/<target>/seed_<what>, from the toolkit's own writers
// (scripts/fuzz_seeds.sh adds the files the colmap binary writes).
#include <cstdio>
#include <fstream>

#include "fuzz_target.h"
#include "seed_models.h"

using namespace carf::fuzz;

namespace {

void Write(const fs::path& out, const std::string& target, const std::string& what, const std::string& bytes) {
  if (!Targets().count(target)) {
    std::fprintf(stderr, "fuzz_make_seeds: no target %s\n", target.c_str());
    std::exit(1);
  }
  fs::create_directories(out / target);
  std::ofstream(out / target / ("seed_" + what), std::ios::binary) << bytes;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds OUT_DIR\n");
    return 2;
  }
  const fs::path out = argv[1];
  const FileSet& model = TinyColmapModel();
  for (const char* stem : {"cameras", "images", "points3D"}) {
    Write(out, std::string("colmap_") + stem + "_bin", "carf", model.at(std::string(stem) + ".bin"));
    Write(out, std::string("colmap_") + stem + "_txt", "carf", model.at(std::string(stem) + ".txt"));
  }
  Write(out, "colmap_database", "carf", TinyDatabase());
  Write(out, "inria_ply", "carf", TinyPly());
  Write(out, "safetensors", "text_model", TinyTextModel().at("model.safetensors"));
  Write(out, "safetensors", "field", TinyField().at("field.safetensors"));
  Write(out, "text_model_safetensors", "carf", TinyTextModel().at("model.safetensors"));
  Write(out, "text_config_json", "carf", TinyTextModel().at("config.json"));
  Write(out, "text_vocab_txt", "carf", TinyTextModel().at("vocab.txt"));
  Write(out, "queries_txt", "carf", TinyQueries().at("queries.txt"));
  Write(out, "queries_json", "carf", TinyQueries().at("queries.json"));
  Write(out, "candidates_json", "carf", TinyMasks().at("candidates.json"));
  Write(out, "coco_json", "carf", TinyMasks().at("coco.json"));
  Write(out, "reflerf_json", "carf", TinyMasks().at("reflerf.json"));
  Write(out, "workspace_json", "carf", TinyWorkspaceManifest());
  Write(out, "pairs_tsv", "carf", TinyPairs());
  Write(out, "view_list", "carf", TinyViewList());
  Write(out, "pretrain_checkpoint", "carf", TinyPretrainCheckpoint());
  Write(out, "field_config_json", "carf", TinyField().at("config.json"));
  Write(out, "field_safetensors", "carf", TinyField().at("field.safetensors"));
  Write(out, "field_checkpoint", "carf", TinyField().at("checkpoint/state.bin"));
  Write(out, "query_camera_file", "carf", TinyPinholeCameras().at("cameras.txt"));
  Write(out, "scenes_tsv", "carf", "# images\tqueries\tworkspace\ns/images\ts/queries.txt\tws_a\n");
  Write(out, "scenes_tsv", "header", "images\tqueries\tworkspace\tmasks\tground_truth\ns/images\ts/queries.txt\tws_b\t-\t-\n");
  for (const auto& [name, fn] : Targets()) {
    if (!fs::is_directory(out / name)) {
      std::fprintf(stderr, "fuzz_make_seeds: target %s has no seed\n", name.c_str());
      return 1;
    }
  }
  std::printf("fuzz_make_seeds: %zu targets seeded in %s\n", Targets().size(), out.c_str());
  return 0;
}
