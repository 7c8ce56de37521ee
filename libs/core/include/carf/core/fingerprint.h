// Content fingerprints of stage inputs, recorded in workspace.json so that a
// stage (and the pipeline) can tell whether its outputs are up to date.
// Format: "fnv1a64:<16 hex digits>". FNV-1a is not cryptographic; it detects
// changed inputs, not tampering.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace carf {

class Fnv1a64 {
 public:
  void Update(const void* data, size_t size);
  void Update(std::string_view s) { Update(s.data(), s.size()); }
  uint64_t value() const { return hash_; }
  std::string Hex() const;

 private:
  uint64_t hash_ = 14695981039346656037ull;  // FNV-1a 64-bit offset basis
};

// Fingerprint of one file's bytes.
std::string FingerprintFile(const std::filesystem::path& path);

// Fingerprint of a set of files below `root`: their relative names, sizes and
// contents, in the given order.
std::string FingerprintFiles(const std::filesystem::path& root,
                             const std::vector<std::filesystem::path>& relative_files);

std::string FingerprintString(std::string_view s);

}  // namespace carf
