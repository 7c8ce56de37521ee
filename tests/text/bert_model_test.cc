// Encoder behaviour that needs no reference framework: loading checks,
// padding masks, truncation, and the errors users see.
#include "carf/text/bert_model.h"

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "carf/text/safetensors.h"
#include "carf/text/text_encoder.h"
#include "testing/test_util.h"
#include "text_test_util.h"

namespace carf::text {
namespace {

using namespace carf::text::testing;

std::string WithField(const std::string& json_text, const char* key, int value) {
  nlohmann::json j = nlohmann::json::parse(json_text);
  j[key] = value;
  return j.dump();
}

std::string LoadError(const fs::path& dir) {
  try {
    TextEncoder::Load(dir);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(BertModelTest, LoadsTinyModelAndEncodes) {
  carf::testing::TempDir tmp;
  WriteTinyBert(tmp.path());
  const auto encoder = TextEncoder::Load(tmp.path());
  EXPECT_EQ(encoder->hidden_size(), 16);
  EXPECT_EQ(encoder->max_length(), 12);
  const TextEmbedding e = encoder->Encode("the red chair");
  EXPECT_EQ(e.num_tokens(), 5);
  EXPECT_EQ(e.token_states.rows(), 5);
  EXPECT_EQ(e.token_states.cols(), 16);
  EXPECT_EQ(e.WordStates().rows(), 3);
  EXPECT_TRUE(e.WordStates().isApprox(e.token_states.middleRows(1, 3)));
  EXPECT_TRUE(e.sentence.isApprox(e.token_states.colwise().mean()));
  EXPECT_TRUE(e.token_states.allFinite());
  // Post-LayerNorm output: each row has mean ≈ beta's mean; not all rows equal.
  EXPECT_GT((e.token_states.row(1) - e.token_states.row(2)).norm(), 1e-3);
  // Deterministic.
  EXPECT_EQ(encoder->Encode("the red chair").token_states, e.token_states);
}

TEST(BertModelTest, BatchWithPaddingMatchesSingleSequences) {
  carf::testing::TempDir tmp;
  WriteTinyBert(tmp.path());
  const auto encoder = TextEncoder::Load(tmp.path());
  const std::vector<std::string> texts = {"a", "the red chair on the left", "small wooden lamp near the window"};
  const auto batch = encoder->EncodeBatch(texts);
  ASSERT_EQ(batch.size(), texts.size());
  for (size_t i = 0; i < texts.size(); ++i) {
    const TextEmbedding single = encoder->Encode(texts[i]);
    ASSERT_EQ(batch[i].ids, single.ids);
    EXPECT_LT((batch[i].token_states - single.token_states).cwiseAbs().maxCoeff(), 1e-5) << texts[i];
    EXPECT_LT((batch[i].sentence - single.sentence).cwiseAbs().maxCoeff(), 1e-5) << texts[i];
  }
}

TEST(BertModelTest, PaddingContentNeverLeaksIntoTokens) {
  carf::testing::TempDir tmp;
  WriteTinyBert(tmp.path());
  const auto encoder = TextEncoder::Load(tmp.path());
  const BertModel& model = encoder->model();
  const std::vector<int32_t> a = {2, 5, 7, 8, 3, 0, 0, 0};
  const std::vector<int32_t> b = {2, 5, 7, 8, 3, 9, 10, 11};  // different ids under the mask
  const std::vector<uint8_t> mask = {1, 1, 1, 1, 1, 0, 0, 0};
  const RowMatrixXf sa = model.Forward(a, mask, 1, 8);
  const RowMatrixXf sb = model.Forward(b, mask, 1, 8);
  EXPECT_LT((sa.topRows(5) - sb.topRows(5)).cwiseAbs().maxCoeff(), 1e-6);
  const RowMatrixXf unpadded = model.Forward({2, 5, 7, 8, 3});
  EXPECT_LT((sa.topRows(5) - unpadded).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_THROW(model.Forward(a, std::vector<uint8_t>(8, 0), 1, 8), InputError);
  EXPECT_THROW(model.Forward({2, 500, 3}), InputError);
  EXPECT_THROW(model.Forward(std::vector<int32_t>(13, 5)), InputError);  // > max positions
}

TEST(BertModelTest, OverLongQueriesAreTruncated) {
  carf::testing::TempDir tmp;
  WriteTinyBert(tmp.path());
  const auto encoder = TextEncoder::Load(tmp.path());
  const TextEmbedding e = encoder->Encode("the red chair on the left of the small wooden table near the window");
  EXPECT_EQ(e.num_tokens(), 12);
  EXPECT_EQ(e.tokens.back(), "[SEP]");
  EXPECT_EQ(e.num_dropped_pieces, 14 - 10);

  TextEncoderOptions options;
  options.max_length = 4;
  const auto short_encoder = TextEncoder::Load(tmp.path(), options);
  EXPECT_EQ(short_encoder->Encode("the red chair on").num_tokens(), 4);
}

TEST(BertModelTest, AcceptsBertPrefixAndGammaBetaNames) {
  carf::testing::TempDir tmp;
  WriteTinyBert(tmp.path());
  const auto reference = TextEncoder::Load(tmp.path())->Encode("the red chair");
  // Rename every tensor to the old style and reload.
  const auto file = SafetensorsFile::Open(tmp / "model.safetensors");
  std::vector<RawTensor> renamed;
  for (const auto& [name, info] : file->tensors()) {
    std::string n = "bert." + name;
    for (const auto& [from, to] : {std::pair<std::string, std::string>{"LayerNorm.weight", "LayerNorm.gamma"},
                                   {"LayerNorm.bias", "LayerNorm.beta"}}) {
      if (const size_t p = n.find(from); p != std::string::npos) n.replace(p, from.size(), to);
    }
    renamed.push_back({n, "F32", info.shape,
                       std::string(reinterpret_cast<const char*>(file->Data(info)), info.num_bytes)});
  }
  fs::create_directories(tmp / "old");
  WriteSafetensors(tmp / "old" / "model.safetensors", renamed);
  fs::copy_file(tmp / "config.json", tmp / "old" / "config.json");
  fs::copy_file(tmp / "vocab.txt", tmp / "old" / "vocab.txt");
  EXPECT_EQ(TextEncoder::Load(tmp / "old")->Encode("the red chair").token_states, reference.token_states);
}

// The vocabulary must belong to the model: a model with rows padded to a
// multiple P of 8..128, fewer than P rows past the tokens, loads; one with
// more rows than that (another model's vocab.txt beside it, or a truncated
// one) is refused.
TEST(BertModelTest, VocabularyOfAnotherModelIsRefused) {
  carf::testing::TempDir tmp;
  for (int rows : {72, 80, 96, 128}) {  // 71 tokens padded to a multiple of 8, 16, 32, 128
    TinyBertSpec padded;
    padded.vocab_size = rows;
    WriteTinyBert(tmp / ("padded" + std::to_string(rows)), padded);
    EXPECT_EQ(LoadError(tmp / ("padded" + std::to_string(rows))), "") << rows;
  }
  for (int rows : {100, 74, 136}) {  // no multiple of 8; 74 is 2 x 37; 136 = 17 x 8 with 65 rows short
    TinyBertSpec truncated;
    truncated.vocab_size = rows;
    WriteTinyBert(tmp / ("short" + std::to_string(rows)), truncated);
    EXPECT_NE(LoadError(tmp / ("short" + std::to_string(rows))).find("tokens but config.json has vocab_size"), std::string::npos)
        << rows;
  }
  TinyBertSpec other;
  other.vocab_size = 300;
  WriteTinyBert(tmp / "other", other);
  const std::string msg = LoadError(tmp / "other");
  EXPECT_TRUE(IsOneLine(msg)) << msg;
  EXPECT_NE(msg.find((tmp / "other" / "vocab.txt").string() + ": 71 tokens but config.json has vocab_size 300"),
            std::string::npos)
      << msg;
}

TEST(BertModelTest, BadModelFoldersGiveOneLineErrorsNamingTheFile) {
  carf::testing::TempDir tmp;
  const fs::path dir = tmp / "model";
  WriteTinyBert(dir);

  // config.json disagreeing with the weights: shape mismatch.
  std::string config = ReadAll(dir / "config.json");
  WriteText(dir / "config.json", WithField(config, "hidden_size", 32));
  std::string msg = LoadError(dir);
  EXPECT_TRUE(IsOneLine(msg)) << msg;
  EXPECT_NE(msg.find((dir / "model.safetensors").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("shape"), std::string::npos) << msg;
  WriteText(dir / "config.json", config);

  // More layers requested than stored: a missing tensor.
  WriteText(dir / "config.json", WithField(config, "num_hidden_layers", 3));
  msg = LoadError(dir);
  EXPECT_NE(msg.find("encoder.layer.2"), std::string::npos) << msg;
  WriteText(dir / "config.json", config);

  // Broken config.json.
  WriteText(dir / "config.json", R"({"hidden_size": 16})");
  msg = LoadError(dir);
  EXPECT_TRUE(IsOneLine(msg)) << msg;
  EXPECT_NE(msg.find("config.json"), std::string::npos) << msg;
  WriteText(dir / "config.json", config);

  // Truncated weights.
  const std::string weights = ReadAll(dir / "model.safetensors");
  WriteText(dir / "model.safetensors", weights.substr(0, weights.size() / 2));
  msg = LoadError(dir);
  EXPECT_TRUE(IsOneLine(msg)) << msg;
  EXPECT_NE(msg.find((dir / "model.safetensors").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  WriteText(dir / "model.safetensors", weights);

  // Vocabulary without the special tokens.
  const std::string vocab = ReadAll(dir / "vocab.txt");
  WriteText(dir / "vocab.txt", "the\nred\nchair\n");
  msg = LoadError(dir);
  EXPECT_TRUE(IsOneLine(msg)) << msg;
  EXPECT_NE(msg.find((dir / "vocab.txt").string()), std::string::npos) << msg;
  // A valid vocabulary with one token more than the model has rows.
  WriteText(dir / "vocab.txt", vocab + "extra\n");
  msg = LoadError(dir);
  EXPECT_TRUE(IsOneLine(msg)) << msg;
  EXPECT_NE(msg.find("tokens but config.json has vocab_size"), std::string::npos) << msg;
  WriteText(dir / "vocab.txt", vocab);

  // Missing file, missing folder.
  fs::remove(dir / "model.safetensors");
  msg = LoadError(dir);
  EXPECT_NE(msg.find((dir / "model.safetensors").string()), std::string::npos) << msg;
  msg = LoadError(tmp / "nowhere");
  EXPECT_NE(msg.find("nowhere"), std::string::npos) << msg;
  EXPECT_NE(msg.find("fetch_text_model.sh"), std::string::npos) << msg;
}

}  // namespace
}  // namespace carf::text
