// The C++ encoder against an independent PyTorch implementation
// (bert_reference.py, Debian's python3-torch): a tiny random BERT in several
// storage variants, and the installed default model. Skipped when torch is
// not importable.
#include <gtest/gtest.h>

#include "carf/text/bert_model.h"
#include "carf/text/text_encoder.h"
#include "testing/test_util.h"
#include "text_test_util.h"

namespace carf::text {
namespace {

using namespace carf::text::testing;
using carf::testing::Quote;
using carf::testing::RunCommand;

std::string Python() {
  const char* v = std::getenv("CARF_PYTHON");
  return v && *v ? v : "/usr/bin/python3";
}

bool TorchAvailable() {
  static const bool available = RunCommand(Python() + " -c 'import torch'").exit_code == 0;
  return available;
}

fs::path Script() { return fs::path(CARF_TEXT_TEST_DIR) / "bert_reference.py"; }

RowMatrixXf ToMatrix(const nlohmann::json& rows) {
  RowMatrixXf m(rows.size(), rows.at(0).size());
  for (size_t r = 0; r < rows.size(); ++r) {
    for (size_t c = 0; c < rows[r].size(); ++c) m(r, c) = rows[r][c].get<float>();
  }
  return m;
}

struct TinyVariant {
  const char* name;
  const char* flags;
};

class TinyReferenceTest : public ::testing::TestWithParam<TinyVariant> {};

TEST_P(TinyReferenceTest, MatchesTorchWithinOneInTenThousand) {
  if (!TorchAvailable()) GTEST_SKIP() << Python() << " cannot import torch (apt-get install python3-torch)";
  carf::testing::TempDir tmp;
  const auto r = RunCommand(Python() + " " + Quote(Script()) + " tiny " + Quote(tmp.path()) + " " + GetParam().flags);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto ref = nlohmann::json::parse(ReadAll(tmp / "reference.json"));
  const auto encoder = TextEncoder::Load(tmp.path());
  const BertModel& model = encoder->model();

  double worst = 0.0;
  for (size_t i = 0; i < ref["sequences"].size(); ++i) {
    const auto ids = ref["sequences"][i].get<std::vector<int32_t>>();
    const RowMatrixXf expected = ToMatrix(ref["single"][i]);
    const RowMatrixXf actual = model.Forward(ids);
    ASSERT_EQ(actual.rows(), expected.rows());
    ASSERT_EQ(actual.cols(), expected.cols());
    const double err = (actual - expected).cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    EXPECT_LT(err, 1e-4) << "sequence " << i;
  }
  // The padded, masked batch (rows of padding positions are not compared).
  const auto& batch = ref["batch"];
  const int length = batch["length"].get<int>();
  const auto ids = batch["ids"].get<std::vector<int32_t>>();
  const auto mask_ints = batch["mask"].get<std::vector<int>>();
  const std::vector<uint8_t> mask(mask_ints.begin(), mask_ints.end());
  const int num = static_cast<int>(ids.size()) / length;
  const RowMatrixXf actual = model.Forward(ids, mask, num, length);
  const RowMatrixXf expected = ToMatrix(batch["states"]);
  for (Eigen::Index row = 0; row < actual.rows(); ++row) {
    if (!mask[row]) continue;
    const double err = (actual.row(row) - expected.row(row)).cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    EXPECT_LT(err, 1e-4) << "batch row " << row;
  }
  RecordProperty("max_abs_error", std::to_string(worst));
  std::printf("[ %s ] max abs error vs torch: %.3g\n", GetParam().name, worst);
}

INSTANTIATE_TEST_SUITE_P(
    Variants, TinyReferenceTest,
    ::testing::Values(TinyVariant{"f32", "--dtype F32"},
                      TinyVariant{"f32_unaligned_bert_prefix", "--dtype F32 --unaligned --names bert --seed 1"},
                      TinyVariant{"f16_gamma_beta", "--dtype F16 --names gamma --seed 2"},
                      TinyVariant{"bf16", "--dtype BF16 --seed 3"},
                      TinyVariant{"gelu_tanh_eps", "--act gelu_new --eps 0.1 --seed 4"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(DefaultModelReferenceTest, MatchesTorchPerTokenCosine) {
  if (!TorchAvailable()) GTEST_SKIP() << Python() << " cannot import torch (apt-get install python3-torch)";
  const fs::path dir = InstalledModelDir();
  if (dir.empty()) GTEST_SKIP() << "default text model not installed (scripts/fetch_text_model.sh)";
  const auto encoder = TextEncoder::Load(dir);
  const std::vector<std::string> sentences = {
      "the red chair on the left",
      "a small wooden table next to the window, with two cups on it",
      "Café au lait in the white mug!",
      "the plant",
      "the cushion on the sofa that is closest to the camera and the lamp behind it, partly hidden by the "
      "curtain"};
  nlohmann::json input = {{"sequences", nlohmann::json::array()}};
  std::vector<TextEmbedding> ours;
  for (const auto& s : sentences) {
    ours.push_back(encoder->Encode(s));
    input["sequences"].push_back(ours.back().ids);
  }
  carf::testing::TempDir tmp;
  WriteText(tmp / "ids.json", input.dump());
  const auto r = RunCommand(Python() + " " + Quote(Script()) + " run " + Quote(dir) + " " + Quote(tmp / "ids.json") +
                            " " + Quote(tmp / "out.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto out = nlohmann::json::parse(ReadAll(tmp / "out.json"));
  double min_cos = 1.0, max_err = 0.0;
  for (size_t i = 0; i < sentences.size(); ++i) {
    const RowMatrixXf expected = ToMatrix(out["states"][i]);
    const RowMatrixXf& actual = ours[i].token_states;
    ASSERT_EQ(actual.rows(), expected.rows());
    for (Eigen::Index t = 0; t < actual.rows(); ++t) {
      const double cos = actual.row(t).dot(expected.row(t)) / (actual.row(t).norm() * expected.row(t).norm());
      min_cos = std::min(min_cos, cos);
      EXPECT_GT(cos, 0.9999) << sentences[i] << " token " << t;
    }
    max_err = std::max<double>(max_err, (actual - expected).cwiseAbs().maxCoeff());
  }
  std::printf("[ default model ] min per-token cosine %.8f, max abs error %.3g\n", min_cos, max_err);
}

}  // namespace
}  // namespace carf::text
