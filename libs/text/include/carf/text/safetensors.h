// A read-only, memory-mapped safetensors file.
//
// Layout: u64 little-endian header length N, N bytes of JSON
// {"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ...,
//  "__metadata__": {...}}, then the byte buffer; offsets are relative to the
// buffer start. Open() validates the header against the file: N fits the file,
// every tensor's [begin, end) lies inside the buffer and holds exactly
// numel * sizeof(dtype) bytes. Tensors are stored row-major (C order).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace carf::text {

enum class DType { kF32, kF16, kBF16, kF64, kI64, kI32, kI16, kI8, kU8, kBool };

const char* DTypeName(DType dtype);
size_t DTypeSize(DType dtype);

struct TensorInfo {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;  // empty for a scalar
  size_t offset = 0;           // from the start of the file
  size_t num_bytes = 0;
  int64_t numel() const;
  std::string ShapeString() const;  // "[30522, 384]"
};

class SafetensorsFile {
 public:
  // Throws InputError naming `path` when the file is missing, truncated, or
  // its header is malformed or inconsistent with the file size.
  static std::shared_ptr<const SafetensorsFile> Open(const std::filesystem::path& path);
  ~SafetensorsFile();
  SafetensorsFile(const SafetensorsFile&) = delete;
  SafetensorsFile& operator=(const SafetensorsFile&) = delete;

  const std::filesystem::path& path() const { return path_; }
  // nullptr when absent.
  const TensorInfo* Find(const std::string& name) const;
  const std::map<std::string, TensorInfo>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }

  // Raw bytes of a tensor inside the mapping (valid while this object lives).
  const uint8_t* Data(const TensorInfo& info) const { return base_ + info.offset; }

  // The tensor as floats in row-major order: F32 is copied as is, F16 and
  // BF16 are widened exactly; other dtypes, and (with finite_only, as every
  // loader wants) a NaN or infinite value named by tensor and index, throw InputError.
  std::vector<float> ReadFloats(const TensorInfo& info, bool finite_only = true) const;

  // A pointer to the tensor's floats inside the mapping when it is F32 and
  // 4-byte aligned (zero copy), else nullptr; InputError on a value that is not finite.
  const float* MappedFloats(const TensorInfo& info) const;

 private:
  // InputError naming the tensor and the first index whose value is NaN or infinite.
  void CheckFinite(const TensorInfo& info, const float* values) const;
  SafetensorsFile() = default;
  std::filesystem::path path_;
  const uint8_t* base_ = nullptr;
  size_t size_ = 0;
  std::map<std::string, TensorInfo> tensors_;
  std::map<std::string, std::string> metadata_;
};

// Bit-exact conversions used by ReadFloats (exposed for tests).
float HalfToFloat(uint16_t bits);
float BFloat16ToFloat(uint16_t bits);

}  // namespace carf::text
