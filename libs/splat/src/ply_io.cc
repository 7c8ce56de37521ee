#include "carf/splat/ply_io.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <istream>
#include <map>
#include <sstream>
#include <algorithm>
#include <vector>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::splat {
namespace {

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseType(const std::string& s, PlyType* t, int* size) {
  static const std::map<std::string, std::pair<PlyType, int>> kTypes = {
      {"char", {PlyType::kInt8, 1}},     {"int8", {PlyType::kInt8, 1}},     {"uchar", {PlyType::kUint8, 1}},
      {"uint8", {PlyType::kUint8, 1}},   {"short", {PlyType::kInt16, 2}},   {"int16", {PlyType::kInt16, 2}},
      {"ushort", {PlyType::kUint16, 2}}, {"uint16", {PlyType::kUint16, 2}}, {"int", {PlyType::kInt32, 4}},
      {"int32", {PlyType::kInt32, 4}},   {"uint", {PlyType::kUint32, 4}},   {"uint32", {PlyType::kUint32, 4}},
      {"float", {PlyType::kFloat32, 4}}, {"float32", {PlyType::kFloat32, 4}}, {"double", {PlyType::kFloat64, 8}},
      {"float64", {PlyType::kFloat64, 8}}};
  auto it = kTypes.find(s);
  if (it == kTypes.end()) return false;
  *t = it->second.first;
  *size = it->second.second;
  return true;
}

float ReadScalar(const char* p, PlyType t) {
  switch (t) {
    case PlyType::kInt8: { int8_t v; std::memcpy(&v, p, 1); return v; }
    case PlyType::kUint8: { uint8_t v; std::memcpy(&v, p, 1); return v; }
    case PlyType::kInt16: { int16_t v; std::memcpy(&v, p, 2); return v; }
    case PlyType::kUint16: { uint16_t v; std::memcpy(&v, p, 2); return v; }
    case PlyType::kInt32: { int32_t v; std::memcpy(&v, p, 4); return static_cast<float>(v); }
    case PlyType::kUint32: { uint32_t v; std::memcpy(&v, p, 4); return static_cast<float>(v); }
    case PlyType::kFloat32: { float v; std::memcpy(&v, p, 4); return v; }
    case PlyType::kFloat64: { double v; std::memcpy(&v, p, 8); return static_cast<float>(v); }
  }
  return 0.0f;
}

struct Property {
  std::string name;
  PlyType type = PlyType::kFloat32;
  int offset = 0;
};

struct Element {
  std::string name;
  size_t count = 0;
  int stride = 0;
  bool has_list = false;
  std::vector<Property> properties;
};

// Index of f_rest_<i> style properties: "f_rest_12" with prefix "f_rest_" -> 12.
bool IndexedName(const std::string& name, const std::string& prefix, int* index) {
  if (name.rfind(prefix, 0) != 0 || name.size() == prefix.size()) return false;
  int v = 0;
  for (size_t i = prefix.size(); i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9') return false;
    v = v * 10 + (name[i] - '0');
    if (v > 100000) return false;
  }
  *index = v;
  return true;
}

}  // namespace

GaussianSet ReadGaussiansPly(std::istream& in, const std::string& name) {
  std::string line;
  if (!std::getline(in, line) || (line != "ply" && line != "ply\r")) ThrowInput("{}: not a PLY file", name);
  std::vector<Element> elements;
  bool format_ok = false;
  for (;;) {
    // A line cut off by the end of the file is a truncated header too.
    if (!std::getline(in, line) || in.eof()) ThrowInput("{}: truncated PLY header (no end_header)", name);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "end_header") break;
    if (word == "comment" || word == "obj_info" || word.empty()) continue;
    if (word == "format") {
      std::string fmt;
      ls >> fmt;
      if (fmt != "binary_little_endian")
        ThrowInput("{}: PLY format '{}' is not supported (need binary_little_endian)", name, fmt);
      format_ok = true;
    } else if (word == "element") {
      Element e;
      long long count = -1;
      ls >> e.name >> count;
      if (!ls || count < 0) ThrowInput("{}: malformed PLY element line '{}'", name, line);
      e.count = static_cast<size_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) ThrowInput("{}: PLY property before any element", name);
      std::string type;
      ls >> type;
      Element& e = elements.back();
      if (type == "list") {
        e.has_list = true;
        continue;
      }
      Property p;
      int size = 0;
      if (!ParseType(type, &p.type, &size)) ThrowInput("{}: unknown PLY property type '{}'", name, type);
      ls >> p.name;
      p.offset = e.stride;
      e.stride += size;
      e.properties.push_back(p);
    } else {
      ThrowInput("{}: unexpected PLY header line '{}'", name, line);
    }
  }
  if (!format_ok) ThrowInput("{}: PLY header has no format line", name);
  // Skip fixed-size elements before the vertices.
  const Element* vertex = nullptr;
  for (const Element& e : elements) {
    if (e.name == "vertex") {
      vertex = &e;
      break;
    }
    if (e.has_list) ThrowInput("{}: PLY element '{}' before the vertices has list properties", name, e.name);
    in.ignore(static_cast<std::streamsize>(e.count * e.stride));
  }
  if (!vertex) ThrowInput("{}: PLY file has no vertex element", name);
  if (vertex->has_list) ThrowInput("{}: PLY vertex element has list properties", name);

  std::map<std::string, const Property*> by_name;
  for (const Property& p : vertex->properties) by_name[p.name] = &p;
  auto require = [&](const std::string& prop) {
    auto it = by_name.find(prop);
    if (it == by_name.end()) ThrowInput("{}: PLY vertex element has no property '{}'", name, prop);
    return it->second;
  };
  const char* kRequired[] = {"x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
                             "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"};
  std::vector<const Property*> base;
  for (const char* p : kRequired) base.push_back(require(p));
  int num_rest = 0, num_extra = 0, idx = 0;
  for (const Property& p : vertex->properties) {
    if (IndexedName(p.name, "f_rest_", &idx)) num_rest = std::max(num_rest, idx + 1);
    if (IndexedName(p.name, "extra_", &idx)) num_extra = std::max(num_extra, idx + 1);
  }
  GaussianSet g;
  int degree = -1;
  for (int d = 0; d <= 3; ++d)
    if (3 * ((d + 1) * (d + 1) - 1) == num_rest) degree = d;
  if (degree < 0) ThrowInput("{}: {} f_rest properties do not match an SH degree (0, 9, 24 or 45)", name, num_rest);
  g.sh_degree = degree;
  g.num_extra = num_extra;
  std::vector<const Property*> rest(num_rest), extra(num_extra);
  for (int i = 0; i < num_rest; ++i) rest[i] = require("f_rest_" + std::to_string(i));
  for (int i = 0; i < num_extra; ++i) extra[i] = require("extra_" + std::to_string(i));

  const size_t n = vertex->count;
  const size_t stride = static_cast<size_t>(vertex->stride);
  std::vector<char> data(n * stride);
  in.read(data.data(), static_cast<std::streamsize>(data.size()));
  if (static_cast<size_t>(in.gcount()) != data.size())
    ThrowInput("{}: truncated PLY data ({} of {} bytes for {} vertices)", name, in.gcount(), data.size(), n);
  // With the vertices last, the data must end where the header's count says:
  // bytes left over mean a damaged file or a wrong count.
  if (&elements.back() == vertex && in.peek() != std::char_traits<char>::eof()) {
    ThrowInput("{}: data continues after the {} vertices the header declares (damaged file or wrong count)", name, n);
  }
  g.Resize(n);
  const int K = g.num_sh_coeffs();
  for (size_t i = 0; i < n; ++i) {
    const char* row = data.data() + i * stride;
    auto get = [&](const Property* p) {
      const float v = ReadScalar(row + p->offset, p->type);
      if (!std::isfinite(v)) ThrowInput("{}: vertex {}: property '{}' is {}, not a finite number", name, i, p->name, v);
      return v;
    };
    for (int a = 0; a < 3; ++a) g.means[i * 3 + a] = get(base[a]);
    for (int c = 0; c < 3; ++c) g.sh[(i * K) * 3 + c] = get(base[3 + c]);
    g.logit_opacities[i] = get(base[6]);
    for (int a = 0; a < 3; ++a) g.log_scales[i * 3 + a] = get(base[7 + a]);
    float q[4], n2 = 0;
    for (int a = 0; a < 4; ++a) {
      q[a] = get(base[10 + a]);
      n2 += q[a] * q[a];
    }
    const float norm = std::sqrt(n2);
    if (!(norm > 0) || !std::isfinite(norm)) {
      q[0] = 1;
      q[1] = q[2] = q[3] = 0;
    } else {
      for (float& v : q) v /= norm;
    }
    for (int a = 0; a < 4; ++a) g.rotations[i * 4 + a] = q[a];
    // f_rest is channel-major: all coefficients of channel 0, then 1, then 2.
    for (int c = 0; c < 3; ++c)
      for (int k = 1; k < K; ++k) g.sh[(i * K + k) * 3 + c] = get(rest[c * (K - 1) + (k - 1)]);
    for (int e = 0; e < num_extra; ++e) g.extra[i * num_extra + e] = get(extra[e]);
  }
  return g;
}

GaussianSet ReadGaussiansPly(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInput("{}: cannot open PLY file", path.string());
  return ReadGaussiansPly(in, path.string());
}

void WriteGaussiansPly(const GaussianSet& g, std::ostream& out) {
  g.Check();
  const size_t n = g.size();
  const int K = g.num_sh_coeffs();
  const int num_rest = 3 * (K - 1);
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\nelement vertex " << n << "\n";
  for (const char* p : {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"})
    header << "property float " << p << "\n";
  for (int i = 0; i < num_rest; ++i) header << "property float f_rest_" << i << "\n";
  header << "property float opacity\n";
  for (int i = 0; i < 3; ++i) header << "property float scale_" << i << "\n";
  for (int i = 0; i < 4; ++i) header << "property float rot_" << i << "\n";
  for (int i = 0; i < g.num_extra; ++i) header << "property float extra_" << i << "\n";
  header << "end_header\n";
  out << header.str();
  const int row_len = 9 + num_rest + 1 + 3 + 4 + g.num_extra;
  std::vector<float> row(row_len);
  for (size_t i = 0; i < n; ++i) {
    int o = 0;
    for (int a = 0; a < 3; ++a) row[o++] = g.means[i * 3 + a];
    for (int a = 0; a < 3; ++a) row[o++] = 0.0f;
    for (int c = 0; c < 3; ++c) row[o++] = g.sh[(i * K) * 3 + c];
    for (int c = 0; c < 3; ++c)
      for (int k = 1; k < K; ++k) row[o++] = g.sh[(i * K + k) * 3 + c];
    row[o++] = g.logit_opacities[i];
    for (int a = 0; a < 3; ++a) row[o++] = g.log_scales[i * 3 + a];
    for (int a = 0; a < 4; ++a) row[o++] = g.rotations[i * 4 + a];
    for (int e = 0; e < g.num_extra; ++e) row[o++] = g.extra[i * g.num_extra + e];
    out.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row_len * sizeof(float)));
  }
  if (!out) ThrowError("writing PLY failed");
}

void WriteGaussiansPly(const GaussianSet& gaussians, const fs::path& path) {
  AtomicOutputFile file(path);
  WriteGaussiansPly(gaussians, file.stream());
  file.Commit();
}

}  // namespace carf::splat
