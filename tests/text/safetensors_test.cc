#include "carf/text/safetensors.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "testing/test_util.h"
#include "text_test_util.h"

namespace carf::text {
namespace {

using namespace carf::text::testing;

RawTensor U16Tensor(const std::string& name, const std::string& dtype, std::vector<int64_t> shape,
                    const std::vector<uint16_t>& bits) {
  RawTensor t{name, dtype, std::move(shape), std::string(bits.size() * 2, '\0')};
  std::memcpy(t.bytes.data(), bits.data(), t.bytes.size());
  return t;
}

// Expects Open() to fail with a one-line InputError naming the file and
// containing `fragment`.
void ExpectOpenError(const fs::path& path, const std::string& fragment) {
  try {
    SafetensorsFile::Open(path);
    FAIL() << "expected InputError for " << path;
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_TRUE(IsOneLine(msg)) << msg;
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
  }
}

TEST(SafetensorsTest, ReadsF32F16Bf16) {
  carf::testing::TempDir tmp;
  const auto path = tmp / "t.safetensors";
  WriteSafetensors(path, {F32Tensor("a", {2, 2}, {1.0f, -2.5f, 3.25f, 1e-30f}),
                          U16Tensor("h", "F16", {6}, {0x3C00, 0xC000, 0x0001, 0x7C00, 0x8000, 0x3555}),
                          U16Tensor("b", "BF16", {3}, {0x3F80, 0xC0A0, 0x0000}),
                          {"ids", "I64", {2}, std::string(16, '\0')}});
  const auto file = SafetensorsFile::Open(path);
  ASSERT_EQ(file->tensors().size(), 4u);
  const TensorInfo* a = file->Find("a");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->shape, (std::vector<int64_t>{2, 2}));
  EXPECT_EQ(file->ReadFloats(*a), (std::vector<float>{1.0f, -2.5f, 3.25f, 1e-30f}));
  ASSERT_NE(file->MappedFloats(*a), nullptr);  // header padded to 8: zero copy
  EXPECT_EQ(file->MappedFloats(*a)[1], -2.5f);

  const std::vector<float> h = file->ReadFloats(*file->Find("h"), /*finite_only=*/false);  // inf and NaN bits too
  EXPECT_EQ(h[0], 1.0f);
  EXPECT_EQ(h[1], -2.0f);
  EXPECT_EQ(h[2], std::ldexp(1.0f, -24));  // smallest subnormal
  EXPECT_TRUE(std::isinf(h[3]));
  EXPECT_TRUE(std::signbit(h[4]) && h[4] == 0.0f);
  EXPECT_NEAR(h[5], 1.0f / 3.0f, 1e-4);
  EXPECT_EQ(file->ReadFloats(*file->Find("b")), (std::vector<float>{1.0f, -5.0f, 0.0f}));
  EXPECT_THROW(file->ReadFloats(*file->Find("ids")), InputError);
  EXPECT_EQ(file->Find("missing"), nullptr);
}

TEST(SafetensorsTest, UnalignedDataIsCopiedNotMapped) {
  carf::testing::TempDir tmp;
  const auto path = tmp / "t.safetensors";
  WriteSafetensors(path, {F32Tensor("a", {3}, {1, 2, 3})}, 1);
  const auto file = SafetensorsFile::Open(path);
  const TensorInfo& a = *file->Find("a");
  if (a.offset % 4 != 0) {
    EXPECT_EQ(file->MappedFloats(a), nullptr);
  }
  EXPECT_EQ(file->ReadFloats(a), (std::vector<float>{1, 2, 3}));
}

TEST(SafetensorsTest, RejectsTruncatedAndInconsistentFiles) {
  carf::testing::TempDir tmp;
  const auto good = tmp / "good.safetensors";
  WriteSafetensors(good, {F32Tensor("a", {4}, {1, 2, 3, 4}), F32Tensor("b", {2}, {5, 6})});
  const std::string bytes = ReadAll(good);

  const auto truncated = tmp / "truncated.safetensors";
  WriteText(truncated, bytes.substr(0, bytes.size() - 4));
  ExpectOpenError(truncated, "truncated");

  const auto tiny = tmp / "tiny.safetensors";
  WriteText(tiny, bytes.substr(0, 5));
  ExpectOpenError(tiny, "truncated");

  const auto header_cut = tmp / "header_cut.safetensors";
  WriteText(header_cut, bytes.substr(0, 20));
  ExpectOpenError(header_cut, "header");

  const auto not_json = tmp / "not_json.safetensors";
  std::string broken = bytes;
  broken[8] = 'x';
  WriteText(not_json, broken);
  ExpectOpenError(not_json, "JSON");

  const auto mismatch = tmp / "mismatch.safetensors";
  WriteSafetensors(mismatch, {{"a", "F32", {3, 2}, std::string(20, '\0')}});
  ExpectOpenError(mismatch, "\"a\"");

  const auto dtype = tmp / "dtype.safetensors";
  WriteSafetensors(dtype, {{"a", "F8_E9", {1}, std::string(1, '\0')}});
  ExpectOpenError(dtype, "dtype");

  ExpectOpenError(tmp / "absent.safetensors", "cannot open");

  // Still parses, but the offsets leave bytes of the buffer to no tensor.
  const auto longer = tmp / "longer.safetensors";
  WriteText(longer, bytes + std::string(8, '\0'));
  ExpectOpenError(longer, "the tensors end at byte 24 of a 32-byte data buffer");
}

TEST(SafetensorsTest, NonFiniteValuesAreRefusedNamingTensorAndIndex) {
  carf::testing::TempDir tmp;
  const auto path = tmp / "nan.safetensors";
  WriteSafetensors(path, {F32Tensor("ok", {2}, {1, 2}), F32Tensor("w", {3}, {1, std::nanf(""), INFINITY})});
  const auto file = SafetensorsFile::Open(path);  // the structure is fine
  EXPECT_EQ(file->ReadFloats(*file->Find("ok")).size(), 2u);
  for (int mapped = 0; mapped < 2; ++mapped) {
    try {
      if (mapped) {
        file->MappedFloats(*file->Find("w"));
      } else {
        file->ReadFloats(*file->Find("w"));
      }
      FAIL() << "expected InputError";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
      EXPECT_NE(msg.find("tensor \"w\": value nan at index 1 is not finite"), std::string::npos) << msg;
    }
  }
}

}  // namespace
}  // namespace carf::text
