#include "carf/text/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>
#include <vector>
#include <limits>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/core/error.h"

namespace carf::text {

namespace {

bool ParseDType(const std::string& name, DType& out) {
  static const std::pair<const char*, DType> kNames[] = {
      {"F32", DType::kF32}, {"F16", DType::kF16}, {"BF16", DType::kBF16}, {"F64", DType::kF64},
      {"I64", DType::kI64}, {"I32", DType::kI32}, {"I16", DType::kI16},   {"I8", DType::kI8},
      {"U8", DType::kU8},   {"BOOL", DType::kBool}};
  for (const auto& [n, d] : kNames) {
    if (name == n) {
      out = d;
      return true;
    }
  }
  return false;
}

}  // namespace

const char* DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kF32: return "F32";
    case DType::kF16: return "F16";
    case DType::kBF16: return "BF16";
    case DType::kF64: return "F64";
    case DType::kI64: return "I64";
    case DType::kI32: return "I32";
    case DType::kI16: return "I16";
    case DType::kI8: return "I8";
    case DType::kU8: return "U8";
    case DType::kBool: return "BOOL";
  }
  return "?";
}

size_t DTypeSize(DType dtype) {
  switch (dtype) {
    case DType::kF64: case DType::kI64: return 8;
    case DType::kF32: case DType::kI32: return 4;
    case DType::kF16: case DType::kBF16: case DType::kI16: return 2;
    case DType::kI8: case DType::kU8: case DType::kBool: return 1;
  }
  return 0;
}

int64_t TensorInfo::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::string TensorInfo::ShapeString() const { return fmt::format("[{}]", fmt::join(shape, ", ")); }

float HalfToFloat(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000) << 16;
  uint32_t exponent = (h >> 10) & 0x1F;
  uint32_t mantissa = h & 0x3FF;
  uint32_t bits;
  if (exponent == 0x1F) {
    bits = sign | 0x7F800000 | (mantissa << 13);  // inf / nan
  } else if (exponent != 0) {
    bits = sign | ((exponent + 112) << 23) | (mantissa << 13);
  } else if (mantissa == 0) {
    bits = sign;  // signed zero
  } else {
    // Subnormal half: normalise into a float.
    exponent = 113;
    while ((mantissa & 0x400) == 0) {
      mantissa <<= 1;
      --exponent;
    }
    bits = sign | (exponent << 23) | ((mantissa & 0x3FF) << 13);
  }
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

float BFloat16ToFloat(uint16_t b) {
  const uint32_t bits = static_cast<uint32_t>(b) << 16;
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

std::shared_ptr<const SafetensorsFile> SafetensorsFile::Open(const std::filesystem::path& path) {
  const std::string name = path.string();
  const int fd = ::open(name.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) ThrowInput("{}: cannot open ({})", name, std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    ThrowInput("{}: cannot stat ({})", name, std::strerror(errno));
  }
  const auto file_size = static_cast<size_t>(st.st_size);
  if (file_size < 8) {
    ::close(fd);
    ThrowInput("{}: truncated safetensors file ({} bytes, no header)", name, file_size);
  }
  void* map = ::mmap(nullptr, file_size, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);  // the mapping keeps the file alive
  if (map == MAP_FAILED) ThrowInput("{}: cannot memory-map ({})", name, std::strerror(errno));

  std::shared_ptr<SafetensorsFile> file(new SafetensorsFile());
  file->path_ = path;
  file->base_ = static_cast<const uint8_t*>(map);
  file->size_ = file_size;

  uint64_t header_size = 0;
  for (int i = 7; i >= 0; --i) header_size = (header_size << 8) | file->base_[i];
  if (header_size > file_size - 8) {
    ThrowInput("{}: truncated or not a safetensors file (header of {} bytes, file of {})", name,
               header_size, file_size);
  }
  const size_t data_start = 8 + header_size;
  const size_t data_size = file_size - data_start;

  nlohmann::json header;
  try {
    header = nlohmann::json::parse(file->base_ + 8, file->base_ + data_start);
  } catch (const nlohmann::json::exception& e) {
    ThrowInput("{}: safetensors header is not valid JSON ({})", name, e.what());
  }
  if (!header.is_object()) ThrowInput("{}: safetensors header is not a JSON object", name);

  for (const auto& item : header.items()) {
    const std::string key = item.key();  // a variable, not a binding: the lambda below captures it
    const auto& entry = item.value();
    if (key == "__metadata__") {
      if (entry.is_object()) {
        for (const auto& [mk, mv] : entry.items()) {
          if (mv.is_string()) file->metadata_[mk] = mv.get<std::string>();
        }
      }
      continue;
    }
    auto bad = [&](const std::string& why) {
      ThrowInput("{}: tensor \"{}\": {}", name, key, why);
    };
    if (!entry.is_object()) bad("entry is not an object");
    TensorInfo info;
    info.name = key;
    const auto dtype = entry.find("dtype");
    if (dtype == entry.end() || !dtype->is_string() || !ParseDType(dtype->get<std::string>(), info.dtype)) {
      bad("missing or unknown dtype");
    }
    const auto shape = entry.find("shape");
    if (shape == entry.end() || !shape->is_array()) bad("missing shape");
    uint64_t numel = 1;
    for (const auto& d : *shape) {
      if (!d.is_number_unsigned()) bad("shape entries must be non-negative integers");
      const uint64_t dim = d.get<uint64_t>();
      if (dim != 0 && numel > std::numeric_limits<uint64_t>::max() / dim / 8) bad("shape too large");
      numel *= dim;
      info.shape.push_back(static_cast<int64_t>(dim));
    }
    const auto offsets = entry.find("data_offsets");
    if (offsets == entry.end() || !offsets->is_array() || offsets->size() != 2 ||
        !(*offsets)[0].is_number_unsigned() || !(*offsets)[1].is_number_unsigned()) {
      bad("missing data_offsets [begin, end]");
    }
    const uint64_t begin = (*offsets)[0].get<uint64_t>();
    const uint64_t end = (*offsets)[1].get<uint64_t>();
    if (begin > end) bad("data_offsets begin > end");
    if (end > data_size) {
      bad(fmt::format("data ends at byte {} of a {}-byte buffer (file truncated?)", end, data_size));
    }
    const uint64_t expected = numel * DTypeSize(info.dtype);
    if (end - begin != expected) {
      bad(fmt::format("{} bytes stored for {} {} ({} expected)", end - begin, DTypeName(info.dtype),
                      info.ShapeString(), expected));
    }
    info.offset = data_start + begin;
    info.num_bytes = end - begin;
    file->tensors_.emplace(key, std::move(info));
  }
  // The format requires the tensors to index the whole buffer without holes or
  // overlaps: a gap or bytes left over mean a damaged or mislabelled file.
  std::vector<std::pair<uint64_t, uint64_t>> spans;
  for (const auto& [key, info] : file->tensors_) {
    if (info.num_bytes > 0) spans.emplace_back(info.offset - data_start, info.offset - data_start + info.num_bytes);
  }
  std::sort(spans.begin(), spans.end());
  uint64_t covered = 0;
  for (const auto& [b, e] : spans) {
    if (b < covered) ThrowInput("{}: tensors overlap at byte {} of the data buffer (damaged file)", name, b);
    if (b > covered) ThrowInput("{}: bytes {}..{} of the data buffer belong to no tensor (damaged file)", name, covered, b);
    covered = e;
  }
  if (covered != data_size) {
    ThrowInput("{}: the tensors end at byte {} of a {}-byte data buffer (damaged or mislabelled file)", name, covered,
               data_size);
  }
  return file;
}

void SafetensorsFile::CheckFinite(const TensorInfo& info, const float* values) const {
  const size_t n = static_cast<size_t>(info.numel());
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(values[i])) {
      ThrowInput("{}: tensor \"{}\": value {} at index {} is not finite", path_.string(), info.name, values[i], i);
    }
  }
}

SafetensorsFile::~SafetensorsFile() {
  if (base_) ::munmap(const_cast<uint8_t*>(base_), size_);
}

const TensorInfo* SafetensorsFile::Find(const std::string& name) const {
  const auto it = tensors_.find(name);
  return it == tensors_.end() ? nullptr : &it->second;
}

const float* SafetensorsFile::MappedFloats(const TensorInfo& info) const {
  if (info.dtype != DType::kF32) return nullptr;
  const uint8_t* p = Data(info);
  if (reinterpret_cast<uintptr_t>(p) % alignof(float) != 0) return nullptr;
  const float* values = reinterpret_cast<const float*>(p);
  CheckFinite(info, values);
  return values;
}

std::vector<float> SafetensorsFile::ReadFloats(const TensorInfo& info, bool finite_only) const {
  const auto n = static_cast<size_t>(info.numel());
  std::vector<float> out(n);
  const uint8_t* p = Data(info);
  switch (info.dtype) {
    case DType::kF32:  // safetensors is little-endian, like every host we build for
      std::memcpy(out.data(), p, n * sizeof(float));
      break;
    case DType::kF16:
    case DType::kBF16: {
      const bool half = info.dtype == DType::kF16;
      for (size_t i = 0; i < n; ++i) {
        const uint16_t bits = static_cast<uint16_t>(p[2 * i] | (p[2 * i + 1] << 8));
        out[i] = half ? HalfToFloat(bits) : BFloat16ToFloat(bits);
      }
      break;
    }
    default:
      ThrowInput("{}: tensor \"{}\" has dtype {}, expected F32, F16 or BF16", path_.string(), info.name,
                 DTypeName(info.dtype));
  }
  if (finite_only) CheckFinite(info, out.data());
  return out;
}

}  // namespace carf::text
