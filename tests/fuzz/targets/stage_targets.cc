// Files the stages write into a workspace and read back, which users also
// bring or edit: workspace.json, pairs.tsv, test_views.txt, the pretraining
// checkpoint, the field (config.json, field.safetensors, its checkpoint),
// and the COLMAP text cameras carf_query --camera renders from.
#include <fstream>

#include "carf/core/test_split.h"
#include "carf/core/workspace.h"
#include "carf/gs_train/checkpoint_io.h"
#include "carf/pairs/pairs_io.h"
#include "carf/refer/field_io.h"
#include "carf/refer/query_views.h"
#include "fuzz_target.h"
#include "seed_models.h"

namespace carf::fuzz {
namespace {

void FuzzFieldFile(const FuzzInput& input, const std::string& fuzzed) {
  for (const auto& [name, content] : TinyField()) {
    if (name != fuzzed) input.WriteOther("field/" + name, content);
  }
  const fs::path file = input.WriteFile("field/" + fuzzed);
  ExpectValueOrInputError(file, [&] { refer::ReadField(input.dir() / "field"); });
}

}  // namespace

CARF_FUZZ_TARGET(workspace_json) {
  const fs::path file = input.WriteFile("ws/workspace.json");
  ExpectValueOrInputError(file, [&] {
    const Workspace ws = Workspace::Open(input.dir() / "ws", Workspace::Mode::kReadOnly);
    for (const char* stage : {"sfm", "pretrain", "masks", "pairs", "train", "render", "eval"}) {
      ws.Stage(stage);
      ws.WhyOutOfDate(stage, {{"images", "fnv1a64:0123456789abcdef"}}, {{"steps", 2000}});
    }
    ws.Entry("split");
  });
}

CARF_FUZZ_TARGET(pairs_tsv) {
  const fs::path file = input.WriteFile("pairs.tsv");
  ExpectValueOrInputError(file, [&] {
    std::ifstream in(file, std::ios::binary);
    pairs::ReadPairsTsv(in, file.string());
  });
}

CARF_FUZZ_TARGET(view_list) {
  const fs::path file = input.WriteFile("test_views.txt");
  ExpectValueOrInputError(file, [&] { ReadViewList(file); });
}

CARF_FUZZ_TARGET(pretrain_checkpoint) {
  const fs::path file = input.WriteFile("state.bin");
  ExpectValueOrInputError(file, [&] { gs_train::ReadCheckpoint(file); });
}

CARF_FUZZ_TARGET(field_config_json) { FuzzFieldFile(input, refer::kFieldConfigFile); }
CARF_FUZZ_TARGET(field_safetensors) { FuzzFieldFile(input, refer::kFieldWeightsFile); }

CARF_FUZZ_TARGET(field_checkpoint) {
  const fs::path file = input.WriteFile("state.bin");
  ExpectValueOrInputError(file, [&] {
    refer::ReadTrainerCheckpoint(file, nlohmann::json::parse(TinyFieldCheckpointMatch()), TinyFieldNumParams());
  });
}

// carf_query --camera cameras.txt (images.txt beside it, valid).
CARF_FUZZ_TARGET(query_camera_file) {
  input.WriteOther("cameras/images.txt", TinyPinholeCameras().at("images.txt"));
  const fs::path file = input.WriteFile("cameras/cameras.txt");
  ExpectValueOrInputError(file, [&] { refer::LoadCameraFileViews(file); });
}

}  // namespace carf::fuzz
