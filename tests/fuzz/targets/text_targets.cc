// The text model folder: model.safetensors, config.json, vocab.txt (each
// fuzzed beside valid companions and loaded the way carf_embed loads it),
// plus the safetensors parser alone over every tensor.
#include "carf/text/safetensors.h"
#include "carf/text/text_encoder.h"
#include "fuzz_target.h"
#include "seed_models.h"

namespace carf::fuzz {
namespace {

void FuzzModelFolderFile(const FuzzInput& input, const std::string& fuzzed) {
  for (const auto& [name, content] : TinyTextModel()) {
    if (name != fuzzed) input.WriteOther("model/" + name, content);
  }
  const fs::path file = input.WriteFile("model/" + fuzzed);
  ExpectValueOrInputError(file, [&] {
    const auto encoder = text::TextEncoder::Load(input.dir() / "model");
    encoder->Encode("the white bowl left of the chopsticks");
  });
}

}  // namespace

CARF_FUZZ_TARGET(safetensors) {
  const fs::path file = input.WriteFile("weights.safetensors");
  ExpectValueOrInputError(file, [&] {
    const auto st = text::SafetensorsFile::Open(file);
    for (const auto& [name, info] : st->tensors()) {
      if (info.dtype == text::DType::kF32 || info.dtype == text::DType::kF16 || info.dtype == text::DType::kBF16) {
        st->ReadFloats(info);
        st->MappedFloats(info);
      }
    }
  });
}

CARF_FUZZ_TARGET(text_model_safetensors) { FuzzModelFolderFile(input, "model.safetensors"); }
CARF_FUZZ_TARGET(text_config_json) { FuzzModelFolderFile(input, "config.json"); }
CARF_FUZZ_TARGET(text_vocab_txt) { FuzzModelFolderFile(input, "vocab.txt"); }

}  // namespace carf::fuzz
