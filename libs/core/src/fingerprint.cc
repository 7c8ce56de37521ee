#include "carf/core/fingerprint.h"

#include <fstream>
#include <vector>

#include <fmt/format.h>

#include "carf/core/error.h"

namespace carf {

void Fnv1a64::Update(const void* data, size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  uint64_t h = hash_;
  for (size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  hash_ = h;
}

std::string Fnv1a64::Hex() const { return fmt::format("fnv1a64:{:016x}", hash_); }

namespace {
void HashFileInto(const std::filesystem::path& path, Fnv1a64* h) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInput("cannot read {}", path.string());
  std::vector<char> buffer(1 << 16);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    h->Update(buffer.data(), static_cast<size_t>(in.gcount()));
  }
}
}  // namespace

std::string FingerprintFile(const std::filesystem::path& path) {
  Fnv1a64 h;
  HashFileInto(path, &h);
  return h.Hex();
}

std::string FingerprintFiles(const std::filesystem::path& root,
                             const std::vector<std::filesystem::path>& relative_files) {
  Fnv1a64 h;
  for (const auto& rel : relative_files) {
    const std::string name = rel.generic_string();
    h.Update(name.data(), name.size() + 1);  // include the terminator: "ab"+"c" != "a"+"bc"
    const uint64_t size = std::filesystem::file_size(root / rel);
    h.Update(&size, sizeof(size));
    HashFileInto(root / rel, &h);
  }
  return h.Hex();
}

std::string FingerprintString(std::string_view s) {
  Fnv1a64 h;
  h.Update(s);
  return h.Hex();
}

}  // namespace carf
