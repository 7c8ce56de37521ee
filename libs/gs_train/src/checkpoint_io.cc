#include "carf/gs_train/checkpoint_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <fstream>
#include <sstream>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::gs_train {

namespace {

constexpr char kMagic[8] = {'C', 'A', 'R', 'F', 'C', 'K', 'P', 'T'};
constexpr uint32_t kVersion = 1;
constexpr uint64_t kMaxCount = uint64_t{1} << 36;

template <typename T>
void Put(std::ostream& out, T v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
void PutVector(std::ostream& out, const std::vector<T>& v) {
  Put<uint64_t>(out, v.size());
  out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(T)));
}
void PutString(std::ostream& out, const std::string& s) {
  Put<uint64_t>(out, s.size());
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}

class Reader {
 public:
  // Knows how many bytes the stream has left, so that an array count is
  // checked against them before anything is allocated (a damaged count made
  // a 200 GB allocation; found by fuzzing).
  Reader(std::istream& in, const std::string& name) : in_(in), name_(name) {
    const auto here = in_.tellg();
    in_.seekg(0, std::ios::end);
    const auto end = in_.tellg();
    in_.seekg(here);
    if (here >= 0 && end >= here) remaining_ = static_cast<uint64_t>(end - here);
  }
  template <typename T>
  T Get() {
    T v{};
    in_.read(reinterpret_cast<char*>(&v), sizeof(T));
    if (!in_) ThrowInput("{}: truncated checkpoint", name_);
    remaining_ -= std::min<uint64_t>(remaining_, sizeof(T));
    return v;
  }
  template <typename T>
  std::vector<T> GetVector() {
    const uint64_t n = Get<uint64_t>();
    if (n > kMaxCount || n * sizeof(T) > remaining_) {
      ThrowInput("{}: corrupt checkpoint (an array of {} values, {} bytes left)", name_, n, remaining_);
    }
    remaining_ -= n * sizeof(T);
    std::vector<T> v(n);
    in_.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
    if (!in_) ThrowInput("{}: truncated checkpoint", name_);
    return v;
  }
  std::string GetString() {
    const std::vector<char> c = GetVector<char>();
    return std::string(c.begin(), c.end());
  }

 private:
  std::istream& in_;
  const std::string& name_;
  uint64_t remaining_ = std::numeric_limits<uint64_t>::max();
};

// InputError naming the array and the first index whose value is NaN or infinite.
void CheckFinite(const std::vector<float>& v, const char* what, const std::string& name) {
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) ThrowInput("{}: {}[{}] is {} (checkpoint damaged)", name, what, i, v[i]);
  }
}

}  // namespace

void WriteCheckpoint(const TrainerState& s, const nlohmann::json& options, std::ostream& out) {
  static_assert(sizeof(float) == 4, "float32 layout");
  out.write(kMagic, sizeof(kMagic));
  Put<uint32_t>(out, kVersion);
  Put<int64_t>(out, s.step);
  const splat::GaussianSet& g = s.gaussians;
  Put<int32_t>(out, g.sh_degree);
  Put<uint64_t>(out, g.size());
  for (const auto* v : {&g.means, &g.log_scales, &g.rotations, &g.logit_opacities, &g.sh}) PutVector(out, *v);
  for (const fitting::AdamMoments& m : s.adam.groups) {
    PutVector(out, m.m);
    PutVector(out, m.v);
    Put<int64_t>(out, m.step);
  }
  PutVector(out, s.stats.grad_accum);
  PutVector(out, s.stats.denom);
  PutVector(out, s.stats.max_radii);
  std::ostringstream rng;
  rng << s.rng;
  PutString(out, rng.str());
  PutVector(out, s.view_order);
  Put<uint64_t>(out, s.view_cursor);
  PutString(out, options.dump());
}

void WriteCheckpoint(const TrainerState& state, const nlohmann::json& options, const fs::path& path) {
  fs::create_directories(path.parent_path());
  AtomicOutputFile file(path, /*binary=*/true);
  WriteCheckpoint(state, options, file.stream());
  file.Commit();  // says why a write failed
}

Checkpoint ReadCheckpoint(std::istream& in, const std::string& name) {
  char magic[8];
  in.read(magic, sizeof(magic));
  if (!in || std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) ThrowInput("{}: not a carf checkpoint", name);
  Reader r(in, name);
  const uint32_t version = r.Get<uint32_t>();
  if (version != kVersion) ThrowInput("{}: checkpoint version {} is not supported (expected {})", name, version, kVersion);
  Checkpoint c;
  TrainerState& s = c.state;
  s.step = r.Get<int64_t>();
  splat::GaussianSet& g = s.gaussians;
  g.sh_degree = r.Get<int32_t>();
  if (g.sh_degree < 0 || g.sh_degree > 3) ThrowInput("{}: corrupt checkpoint (SH degree {})", name, g.sh_degree);
  const uint64_t n = r.Get<uint64_t>();
  for (auto* v : {&g.means, &g.log_scales, &g.rotations, &g.logit_opacities, &g.sh}) *v = r.GetVector<float>();
  const size_t widths[kNumParamGroups] = {3, 3, 4, 1, static_cast<size_t>(g.num_sh_coeffs()) * 3};
  for (int k = 0; k < kNumParamGroups; ++k) {
    fitting::AdamMoments& m = s.adam.groups[k];
    m.m = r.GetVector<float>();
    m.v = r.GetVector<float>();
    m.step = r.Get<int64_t>();
    if (m.m.size() != n * widths[k] || m.v.size() != n * widths[k]) {
      ThrowInput("{}: corrupt checkpoint (Adam moments of {} do not match {} Gaussians)", name,
                 ParamGroupName(static_cast<ParamGroup>(k)), n);
    }
  }
  s.stats.grad_accum = r.GetVector<float>();
  s.stats.denom = r.GetVector<int32_t>();
  s.stats.max_radii = r.GetVector<float>();
  std::istringstream rng(r.GetString());
  rng >> s.rng;
  if (!rng) ThrowInput("{}: corrupt checkpoint (random engine state)", name);
  s.view_order = r.GetVector<uint32_t>();
  s.view_cursor = r.Get<uint64_t>();
  try {
    c.options = nlohmann::json::parse(r.GetString());
  } catch (const nlohmann::json::exception&) {
    ThrowInput("{}: corrupt checkpoint (options)", name);
  }
  if (g.size() != n || s.stats.grad_accum.size() != n || s.stats.denom.size() != n || s.stats.max_radii.size() != n ||
      s.view_cursor > s.view_order.size()) {
    ThrowInput("{}: corrupt checkpoint (array sizes disagree)", name);
  }
  g.Check();
  const std::pair<const std::vector<float>*, const char*> arrays[] = {
      {&g.means, "means"}, {&g.log_scales, "log_scales"}, {&g.rotations, "rotations"},
      {&g.logit_opacities, "logit_opacities"}, {&g.sh, "sh"}};
  for (const auto& [v, what] : arrays) CheckFinite(*v, what, name);
  for (int k = 0; k < kNumParamGroups; ++k) {
    CheckFinite(s.adam.groups[k].m, "adam.m", name);
    CheckFinite(s.adam.groups[k].v, "adam.v", name);
  }
  return c;
}

Checkpoint ReadCheckpoint(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInput("{}: cannot open the checkpoint", path.string());
  return ReadCheckpoint(in, path.string());
}

}  // namespace carf::gs_train
