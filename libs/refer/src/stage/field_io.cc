#include "carf/refer/field_io.h"

#include <cmath>
#include <cstring>
#include <optional>
#include <set>
#include <sstream>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/text/safetensors.h"

namespace carf::refer {

namespace {

using nlohmann::json;

constexpr char kCheckpointMagic[8] = {'C', 'A', 'R', 'F', 'F', 'C', 'K', '1'};
// 2: the features have their own learning-rate group (four Adam moments), and
// the weights' moving average follows the parameters (empty when off).
constexpr uint32_t kCheckpointVersion = 2;

template <typename V>
void Put(std::ostream& out, const V& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof(V));
}
template <typename V>
void PutFloats(std::ostream& out, const V& v) {
  Put(out, static_cast<uint64_t>(v.size()));
  out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(float)));
}
void PutString(std::ostream& out, const std::string& s) {
  Put(out, static_cast<uint64_t>(s.size()));
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}

class Reader {
 public:
  Reader(std::string data, std::string name) : data_(std::move(data)), name_(std::move(name)) {}
  template <typename V>
  V Get() {
    V v;
    Need(sizeof(V));
    std::memcpy(&v, data_.data() + pos_, sizeof(V));
    pos_ += sizeof(V);
    return v;
  }
  std::vector<float> Floats(std::optional<size_t> expected) {
    const uint64_t n = Get<uint64_t>();
    if (n > num_params_limit_) ThrowInput("{}: an array of {} values (checkpoint damaged)", name_, n);
    if (expected && n != *expected) ThrowInput("{}: an array holds {} values where {} were expected", name_, n, *expected);
    Need(n * sizeof(float));
    std::vector<float> v(n);
    if (n > 0) std::memcpy(v.data(), data_.data() + pos_, n * sizeof(float));
    pos_ += n * sizeof(float);
    return v;
  }
  std::string String() {
    const uint64_t n = Get<uint64_t>();
    Need(n);
    std::string s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  bool AtEnd() const { return pos_ == data_.size(); }
  const std::string& name() const { return name_; }

 private:
  void Need(uint64_t n) const {
    if (n > data_.size() - pos_) ThrowInput("{}: truncated (checkpoint damaged)", name_);
  }
  std::string data_;
  std::string name_;
  size_t pos_ = 0;
  uint64_t num_params_limit_ = uint64_t{1} << 40;
};

}  // namespace

void WriteSafetensors(const fs::path& path, const std::vector<NamedTensor>& tensors) {
  json header = json::object();
  size_t offset = 0;
  for (const NamedTensor& t : tensors) {
    size_t numel = 1;
    for (int64_t d : t.shape) numel *= static_cast<size_t>(d);
    header[t.name] = {{"dtype", "F32"}, {"shape", t.shape}, {"data_offsets", {offset, offset + numel * 4}}};
    offset += numel * 4;
  }
  header["__metadata__"] = {{"format", "pt"}, {"producer", "carf"}};
  std::string text = header.dump();
  while ((text.size() + 8) % 8 != 0) text.push_back(' ');  // the data starts 8-byte aligned
  AtomicOutputFile file(path);
  std::ostream& out = file.stream();
  Put(out, static_cast<uint64_t>(text.size()));
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  for (const NamedTensor& t : tensors) {
    size_t numel = 1;
    for (int64_t d : t.shape) numel *= static_cast<size_t>(d);
    out.write(reinterpret_cast<const char*>(t.data), static_cast<std::streamsize>(numel * 4));
  }
  file.Commit();  // says why a write failed
}

void WriteField(const fs::path& dir, const FieldFiles& field) {
  fs::create_directories(dir);
  std::vector<NamedTensor> tensors;
  const int64_t nq = field.lift ? static_cast<int64_t>(field.info.value("queries", json::array()).size()) : 0;
  if (field.lift) {
    CARF_ASSERT(field.lift_vote.size() == static_cast<size_t>(nq) * field.num_gaussians &&
                field.lift_support.size() == field.lift_vote.size());
    tensors.push_back({"lift.vote", {nq, static_cast<int64_t>(field.num_gaussians)}, field.lift_vote.data()});
    tensors.push_back({"lift.support", {nq, static_cast<int64_t>(field.num_gaussians)}, field.lift_support.data()});
    if (!field.lift_logit.empty()) {
      CARF_ASSERT(field.lift_logit.size() == field.lift_vote.size());
      tensors.push_back({"lift.logit", {nq, static_cast<int64_t>(field.num_gaussians)}, field.lift_logit.data()});
    }
  } else {
    const FieldLayout layout = FieldLayout::Build(field.config, field.num_gaussians);
    CARF_ASSERT(field.params.size() == layout.params.total());
    for (const TensorSlot& s : layout.params.slots()) tensors.push_back({s.name, s.shape, field.params.data() + s.offset});
    CARF_ASSERT(field.guard_logit.size() == field.guarded.size() * field.num_gaussians);
    if (!field.guarded.empty()) {
      tensors.push_back({"guard.logit", {static_cast<int64_t>(field.guarded.size()), static_cast<int64_t>(field.num_gaussians)},
                         field.guard_logit.data()});
    }
  }
  std::array<float, kCameraDescriptorSize> mean{}, scale{};
  for (int k = 0; k < kCameraDescriptorSize; ++k) {
    mean[static_cast<size_t>(k)] = static_cast<float>(field.camera_stats.mean[static_cast<size_t>(k)]);
    scale[static_cast<size_t>(k)] = static_cast<float>(field.camera_stats.scale[static_cast<size_t>(k)]);
  }
  tensors.push_back({"camera_stats.mean", {kCameraDescriptorSize}, mean.data()});
  tensors.push_back({"camera_stats.scale", {kCameraDescriptorSize}, scale.data()});
  tensors.push_back({"positions.center", {3}, field.positions.center.data()});
  tensors.push_back({"positions.scale", {1}, &field.positions.scale});
  if (!field.text_stats.empty()) {
    CARF_ASSERT(field.text_stats.scale.size() == field.text_stats.mean.size());
    const int64_t h = static_cast<int64_t>(field.text_stats.mean.size());
    tensors.push_back({"text_stats.mean", {h}, field.text_stats.mean.data()});
    tensors.push_back({"text_stats.scale", {h}, field.text_stats.scale.data()});
  }
  WriteSafetensors(dir / kFieldWeightsFile, tensors);
  json config = field.info;
  config["format"] = "carf-field";
  config["version"] = 1;
  if (field.lift) {
    config["method"] = "lift";
    config.erase("model");
  } else {
    config["model"] = field.config.ToJson();
  }
  config["num_gaussians"] = field.num_gaussians;
  WriteFileAtomic(dir / kFieldConfigFile, config.dump(2) + "\n");
}

namespace {

// The fields of config.json that the field's users read, with their types,
// so that a damaged file is one error naming it (not a JSON type error in
// carf_query or carf_eval).
void CheckFieldInfo(const json& config, const fs::path& path) {
  auto bad = [&](const std::string& what) { ThrowInput("{}: {}", path.string(), what); };
  if (!config.is_object()) bad("expected a JSON object");
  if (!config.contains("format") || config["format"] != "carf-field" || !config.contains("version") ||
      config["version"] != 1) {
    bad("not a carf-field version 1 file");
  }
  for (const char* key : {"model", "text_model", "training", "inputs", "split"}) {
    if (config.contains(key) && !config[key].is_object()) bad(fmt::format("\"{}\" must be an object", key));
  }
  if (config.contains("text_model")) {
    for (const char* key : {"fingerprint", "dir"}) {
      if (config["text_model"].contains(key) && !config["text_model"][key].is_string()) {
        bad(fmt::format("\"text_model\".\"{}\" must be a string", key));
      }
    }
  }
  if (config.contains("queries")) {
    if (!config["queries"].is_array()) bad("\"queries\" must be a list");
    for (const json& q : config["queries"]) {
      if (!q.is_object() || !q.contains("id") || !q["id"].is_string() || !q.contains("text") || !q["text"].is_string()) {
        bad("every query needs an \"id\" and a \"text\" (strings)");
      }
    }
  }
  if (config.contains("split") && config["split"].contains("test_views")) {
    const json& views = config["split"]["test_views"];
    if (!views.is_array()) bad("\"split\".\"test_views\" must be a list");
    for (const json& v : views) {
      if (!v.is_string()) bad("\"split\".\"test_views\" must list image names");
    }
  }
}

}  // namespace

namespace {

// The guarded queries of a field (lift_guard.h): valid, distinct indices into
// its queries, and their logits.
template <typename Read>
void ReadGuard(const json& config, const fs::path& config_path, Read& read, FieldFiles* field) {
  const json lifted = config.contains("guard") && config["guard"].is_object() ? config["guard"].value("lifted", json::array())
                                                                              : json::array();
  if (!lifted.is_array()) ThrowInput("{}: guard.lifted is not a list", config_path.string());
  const size_t nq = config.value("queries", json::array()).size();
  std::set<size_t> seen;
  for (const json& q : lifted) {
    if (!q.is_number_unsigned() || q.get<size_t>() >= nq || !seen.insert(q.get<size_t>()).second) {
      ThrowInput("{}: guard.lifted holds {}, not a distinct query index below {}", config_path.string(), q.dump(), nq);
    }
    field->guarded.push_back(q.get<size_t>());
  }
  if (!field->guarded.empty()) field->guard_logit = read("guard.logit", field->guarded.size() * field->num_gaussians);
}

}  // namespace

FieldFiles ReadField(const fs::path& dir) {
  const fs::path config_path = dir / kFieldConfigFile;
  if (!fs::is_regular_file(config_path)) ThrowInput("{}: no trained field (run carf_train)", config_path.string());
  const json config = ReadJsonFile(config_path);
  CheckFieldInfo(config, config_path);
  FieldFiles field;
  if (config.contains("method") && config["method"] != "field" && config["method"] != "lift") {
    ThrowInput("{}: unknown \"method\" {} (field or lift)", config_path.string(), config["method"].dump());
  }
  field.lift = config.value("method", json("field")) == "lift";
  if (!field.lift) field.config = FieldConfig::FromJson(config.value("model", json::object()), config_path.string());
  try {
    field.num_gaussians = config.at("num_gaussians").get<size_t>();
  } catch (const json::exception&) {
    ThrowInput("{}: missing num_gaussians", config_path.string());
  }
  field.info = config;
  const auto st = text::SafetensorsFile::Open(dir / kFieldWeightsFile);
  // The weights are in the file: a size the file cannot hold is damage, refused before allocating.
  const uint64_t file_bytes = fs::file_size(st->path());
  if (field.num_gaussians > file_bytes / 4) {
    ThrowInput("{}: {} Gaussians do not fit {} ({} bytes)", config_path.string(), field.num_gaussians,
               st->path().string(), file_bytes);
  }
  auto read = [&](const std::string& name, size_t numel) {
    const text::TensorInfo* info = st->Find(name);
    if (!info) ThrowInput("{}: tensor {} is missing", st->path().string(), name);
    if (static_cast<size_t>(info->numel()) != numel) {
      ThrowInput("{}: tensor {} has shape {}, expected {} values", st->path().string(), name, info->ShapeString(),
                 numel);
    }
    std::vector<float> v = st->ReadFloats(*info);
    for (size_t i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i])) ThrowInput("{}: tensor {} holds a non-finite value at index {}", st->path().string(), name, i);
    }
    return v;
  };
  if (field.lift) {
    const size_t nq = config.value("queries", json::array()).size();
    if (nq == 0) ThrowInput("{}: a lift without queries", config_path.string());
    if (nq * field.num_gaussians > file_bytes / 8) {
      ThrowInput("{}: {} queries x {} Gaussians do not fit {}", config_path.string(), nq, field.num_gaussians,
                 st->path().string());
    }
    field.lift_vote = read("lift.vote", nq * field.num_gaussians);
    field.lift_support = read("lift.support", nq * field.num_gaussians);
    if (st->Find("lift.logit")) field.lift_logit = read("lift.logit", nq * field.num_gaussians);
    for (size_t i = 0; i < field.lift_vote.size(); ++i) {
      if (field.lift_vote[i] < 0 || field.lift_vote[i] > 1 || field.lift_support[i] < 0) {
        ThrowInput("{}: lift.vote must lie in [0, 1] and lift.support be >= 0 (index {})", st->path().string(), i);
      }
    }
  } else {
    const FieldLayout layout = FieldLayout::Build(field.config, field.num_gaussians);
    if (layout.params.total() > file_bytes / 4) {
      ThrowInput("{}: the model needs {} weights, more than {} holds", config_path.string(), layout.params.total(),
                 st->path().string());
    }
    field.params.resize(layout.params.total());
    for (const TensorSlot& s : layout.params.slots()) {
      const std::vector<float> v = read(s.name, s.size);
      std::copy(v.begin(), v.end(), field.params.begin() + static_cast<std::ptrdiff_t>(s.offset));
    }
    ReadGuard(config, config_path, read, &field);
  }
  const std::vector<float> mean = read("camera_stats.mean", kCameraDescriptorSize);
  const std::vector<float> scale = read("camera_stats.scale", kCameraDescriptorSize);
  for (size_t k = 0; k < mean.size(); ++k) {
    field.camera_stats.mean[k] = mean[k];
    field.camera_stats.scale[k] = scale[k];
    if (!(scale[k] > 0)) ThrowInput("{}: camera_stats.scale must be positive", st->path().string());
  }
  const std::vector<float> center = read("positions.center", 3);
  const std::vector<float> pscale = read("positions.scale", 1);
  field.positions.center = {center[0], center[1], center[2]};
  field.positions.scale = pscale[0];
  if (!(field.positions.scale > 0)) ThrowInput("{}: positions.scale must be positive", st->path().string());
  if (!field.lift && field.config.text_standardise) {
    const size_t h = static_cast<size_t>(field.config.text_hidden);
    field.text_stats.mean = read("text_stats.mean", h);
    field.text_stats.scale = read("text_stats.scale", h);
    for (float x : field.text_stats.scale) {
      if (!(x > 0)) ThrowInput("{}: text_stats.scale must be positive", st->path().string());
    }
  }
  return field;
}

void WriteTrainerCheckpoint(const fs::path& path, const TrainerState& state, const json& match) {
  fs::create_directories(path.parent_path());
  AtomicOutputFile file(path);
  std::ostream& out = file.stream();
  out.write(kCheckpointMagic, sizeof(kCheckpointMagic));
  Put(out, kCheckpointVersion);
  Put(out, static_cast<int64_t>(state.step));
  PutFloats(out, state.params);
  PutFloats(out, state.average);
  for (const fitting::AdamMoments& m : state.adam) {
    PutFloats(out, m.m);
    PutFloats(out, m.v);
    Put(out, static_cast<int64_t>(m.step));
  }
  std::ostringstream rng;
  rng << state.rng;
  PutString(out, rng.str());
  PutString(out, match.dump());
  file.Commit();  // says why a write failed
}

TrainerState ReadTrainerCheckpoint(const fs::path& path, const json& match, size_t num_params, json* stored_out) {
  if (!fs::is_regular_file(path)) ThrowInput("--resume: no checkpoint at {}", path.string());
  Reader r(ReadFile(path), path.string());
  char magic[8];
  for (char& c : magic) c = r.Get<char>();
  if (std::memcmp(magic, kCheckpointMagic, 8) != 0) ThrowInput("{}: not a field checkpoint", path.string());
  const uint32_t version = r.Get<uint32_t>();
  if (version != kCheckpointVersion) {
    ThrowInput("{}: a checkpoint of version {} (this build reads {}: the optimiser's state changed); rerun without "
               "--resume", path.string(), version, kCheckpointVersion);
  }
  TrainerState s;
  s.step = r.Get<int64_t>();
  {
    const std::vector<float> p = r.Floats(num_params);
    s.params.assign(p.begin(), p.end());
    const std::vector<float> a = r.Floats(std::nullopt);
    if (!a.empty() && a.size() != num_params) ThrowInput("{}: the average holds {} values, not {}", path.string(), a.size(), num_params);
    s.average.assign(a.begin(), a.end());
  }
  for (fitting::AdamMoments& m : s.adam) {
    m.m = r.Floats(std::nullopt);  // sized by its group
    m.v = r.Floats(m.m.size());
    m.step = r.Get<int64_t>();
  }
  std::istringstream rng(r.String());
  rng >> s.rng;
  if (!rng) ThrowInput("{}: damaged random-engine state", path.string());
  json stored;
  try {
    stored = json::parse(r.String());
  } catch (const json::exception&) {
    ThrowInput("{}: damaged options record", path.string());
  }
  if (!r.AtEnd()) ThrowInput("{}: trailing bytes (checkpoint damaged)", path.string());
  if (!stored.is_object()) ThrowInput("{}: damaged options record", path.string());
  for (auto it = match.begin(); it != match.end(); ++it) {
    if (!stored.contains(it.key()) || stored[it.key()] != it.value()) {
      ThrowInput("--resume: {} was written with another {}; rerun without --resume or with the same flags",
                 path.string(), it.key());
    }
  }
  for (const float p : s.params) {
    if (!std::isfinite(p)) ThrowInput("{}: non-finite parameter (checkpoint damaged)", path.string());
  }
  for (const float p : s.average) {
    if (!std::isfinite(p)) ThrowInput("{}: non-finite average (checkpoint damaged)", path.string());
  }
  if (stored_out) *stored_out = std::move(stored);
  return s;
}

}  // namespace carf::refer
