#include "carf/core/workspace.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <ctime>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/kill_point.h"
#include "carf/core/log.h"
#include "carf/core/workspace_layout.h"

namespace carf {
namespace {

constexpr const char* kLockName = ".carf.lock";
constexpr const char* kStagingName = ".staging";
constexpr const char* kJournalName = ".commit.json";
constexpr const char* kReplacedName = ".replaced";

StageStatus StatusFromName(const std::string& s) {
  if (s == "done") return StageStatus::kDone;
  if (s == "failed") return StageStatus::kFailed;
  return StageStatus::kNone;
}

nlohmann::json NewManifest() {
  return {{"format", "carf-workspace"},
          {"version", kWorkspaceFormatVersion},
          {"created_at", UtcNowIso8601()},
          {"stages", nlohmann::json::object()}};
}

// The types Stage() and the split reader rely on, so that a damaged or
// hand-edited manifest is one input error naming the file, not a JSON type
// error deep inside a stage.
void CheckManifestStructure(const nlohmann::json& j, const fs::path& path) {
  auto bad = [&](const std::string& where, const char* want) {
    ThrowInput("{}: {} must be {}", path.string(), where, want);
  };
  for (const auto& [name, record] : j["stages"].items()) {
    const std::string where = "stage \"" + name + "\"";
    if (!record.is_object()) bad(where, "an object");
    for (const char* key : {"status", "finished_at"}) {
      if (record.contains(key) && !record[key].is_string()) bad(where + " \"" + key + "\"", "a string");
    }
    if (record.contains("seconds") && !record["seconds"].is_number()) bad(where + " \"seconds\"", "a number");
    for (const char* key : {"flags", "inputs", "results"}) {
      if (record.contains(key) && !record[key].is_object()) bad(where + " \"" + key + "\"", "an object");
    }
  }
  if (j.contains("split")) {
    const auto& split = j["split"];
    if (!split.is_object() || !split.contains("test_views") || !split["test_views"].is_array()) {
      bad("\"split\"", "an object with a \"test_views\" list");
    }
    for (const auto& v : split["test_views"]) {
      if (!v.is_string()) bad("\"split\".\"test_views\"", "a list of image names");
    }
    if (split.contains("source") && !split["source"].is_string()) bad("\"split\".\"source\"", "a string");
  }
}

nlohmann::json LoadManifest(const fs::path& path) {
  nlohmann::json j = ReadJsonFile(path);
  if (!j.is_object() || !j.contains("format") || j["format"] != "carf-workspace") {
    ThrowInput("{} is not a CaRF workspace manifest", path.string());
  }
  if (!j.contains("version")) j["version"] = kWorkspaceFormatVersion;
  if (!j["version"].is_number_integer()) ThrowInput("{}: \"version\" must be an integer", path.string());
  const int version = j["version"].get<int>();
  if (version > kWorkspaceFormatVersion) {
    ThrowInput("{} has format version {}, newer than this toolkit's {}", path.string(), version,
               kWorkspaceFormatVersion);
  }
  if (!j.contains("stages") || !j["stages"].is_object()) j["stages"] = nlohmann::json::object();
  CheckManifestStructure(j, path);
  return j;
}

}  // namespace

std::string UtcNowIso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string StageStatusName(StageStatus s) {
  switch (s) {
    case StageStatus::kDone: return "done";
    case StageStatus::kFailed: return "failed";
    case StageStatus::kNone: break;
  }
  return "none";
}

FileLock::FileLock(const fs::path& path) {
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  // A runtime failure (exit 1), not bad input: a read-only or full disk, permissions.
  if (fd_ < 0) {
    ThrowError("workspace {} is not writable: cannot open its lock file: {}", path.parent_path().string(),
               std::strerror(errno));
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    std::string holder;
    char buf[64] = {0};
    if (::pread(fd_, buf, sizeof(buf) - 1, 0) > 0) holder = buf;
    ::close(fd_);
    fd_ = -1;
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    ThrowInput("workspace {} is in use by another stage{}", path.parent_path().string(),
               holder.empty() ? "" : " (pid " + holder + ")");
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] ssize_t n = ::pwrite(fd_, pid.data(), pid.size(), 0);
  }
}

FileLock::~FileLock() {
  if (fd_ >= 0) {
    [[maybe_unused]] int r = ::ftruncate(fd_, 0);
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

Workspace Workspace::Open(const fs::path& root_in, Mode mode) {
  Workspace ws;
  std::error_code ec;
  ws.root_ = fs::absolute(root_in, ec).lexically_normal();
  if (ws.root_.has_filename() == false) ws.root_ = ws.root_.parent_path();
  const fs::path manifest_path = ws.root_ / layout::kManifest;
  const bool exists = fs::exists(ws.root_);
  if (exists && !fs::is_directory(ws.root_)) ThrowInput("workspace {} is not a folder", ws.root_.string());
  if (fs::exists(manifest_path)) {
    ws.manifest_ = LoadManifest(manifest_path);
  } else {
    if (mode != Mode::kCreate) ThrowInput("{} is not a CaRF workspace (no {})", ws.root_.string(), layout::kManifest);
    if (exists && !fs::is_empty(ws.root_)) {
      ThrowInput("{} is not empty and not a CaRF workspace; refusing to write into it",
                 ws.root_.string());
    }
    fs::create_directories(ws.root_, ec);
    if (ec) ThrowInput("cannot create workspace {}: {}", ws.root_.string(), ec.message());
    ws.manifest_ = NewManifest();
  }
  if (mode == Mode::kReadOnly) {
    // A reader must not see a half-finished commit: finish it when no writer holds the lock.
    if (fs::exists(ws.root_ / kJournalName)) {
      try {
        ws.lock_ = std::make_unique<FileLock>(ws.root_ / kLockName);
        ws.RollForward(ReadJsonFile(ws.root_ / kJournalName));
        ws.manifest_ = LoadManifest(manifest_path);
      } catch (const Error& e) {
        log::Warn("{}: an interrupted commit is pending ({})", ws.root_.string(), e.what());
      }
      ws.lock_.reset();
    }
    return ws;
  }
  ws.lock_ = std::make_unique<FileLock>(ws.root_ / kLockName);
  KillPoint("workspace.open");
  // A stage killed while committing: finish its commit (its outputs were complete).
  if (fs::exists(ws.root_ / kJournalName)) {
    const nlohmann::json journal = ReadJsonFile(ws.root_ / kJournalName);
    log::Warn("{}: finishing a stage's commit, interrupted by a killed process", ws.root_.string());
    ws.RollForward(journal);
  }
  // Leftovers of a killed stage: staging folders are scratch by definition.
  fs::remove_all(ws.root_ / kStagingName, ec);
  if (!fs::exists(manifest_path)) ws.SaveManifest();
  return ws;
}

Workspace::Workspace(Workspace&&) noexcept = default;
Workspace& Workspace::operator=(Workspace&&) noexcept = default;
Workspace::~Workspace() {
  if (!lock_) return;
  std::error_code ec;
  fs::remove(root_ / kStagingName, ec);  // only succeeds when empty
}

void Workspace::RequireWritable() const {
  if (!lock_) throw InternalError("workspace " + root_.string() + " was opened read-only");
}

StageRecord Workspace::Stage(const std::string& stage) const {
  StageRecord r;
  const auto& stages = manifest_["stages"];
  if (!stages.contains(stage)) return r;
  const auto& j = stages[stage];
  r.status = StatusFromName(j.value("status", ""));
  if (j.contains("flags")) r.flags = j["flags"];
  if (j.contains("inputs")) r.inputs = j["inputs"];
  if (j.contains("results")) r.results = j["results"];
  r.seconds = j.value("seconds", 0.0);
  r.finished_at = j.value("finished_at", "");
  return r;
}

namespace {

// The dotted path of the first place where `a` and `b` differ ("" when equal),
// with both values when they are short: "training.steps (2000 -> 3000)".
std::string FirstDifference(const nlohmann::json& recorded, const nlohmann::json& now, const std::string& path) {
  if (recorded == now) return "";
  if (recorded.is_object() && now.is_object()) {
    for (const auto& [key, value] : now.items()) {
      const std::string sub = path.empty() ? key : path + "." + key;
      if (!recorded.contains(key)) return sub + " (new)";
      const std::string d = FirstDifference(recorded[key], value, sub);
      if (!d.empty()) return d;
    }
    for (const auto& [key, value] : recorded.items()) {
      if (!now.contains(key)) return (path.empty() ? key : path + "." + key) + " (gone)";
    }
  }
  const std::string a = recorded.dump(), b = now.dump();
  if (a.size() + b.size() <= 60) return fmt::format("{} ({} -> {})", path.empty() ? "value" : path, a, b);
  return path.empty() ? "value" : path;
}

}  // namespace

std::string Workspace::WhyOutOfDate(const std::string& stage, const nlohmann::json& inputs,
                                    const nlohmann::json& flags) const {
  const StageRecord r = Stage(stage);
  if (r.status == StageStatus::kNone) return "never run";
  if (r.status != StageStatus::kDone) return "last run failed";
  const std::string f = FirstDifference(r.flags, flags, "");
  if (!f.empty()) return "flags changed: " + f;
  const std::string i = FirstDifference(r.inputs, inputs, "");
  if (!i.empty()) return "input changed: " + i;
  return "";
}

bool Workspace::IsUpToDate(const std::string& stage, const nlohmann::json& inputs,
                           const nlohmann::json& flags) const {
  return WhyOutOfDate(stage, inputs, flags).empty();
}

Workspace::Staging::Staging(fs::path dir) : dir_(std::move(dir)) {}
Workspace::Staging::Staging(Staging&& other) noexcept : dir_(std::move(other.dir_)) { other.dir_.clear(); }
Workspace::Staging::~Staging() {
  if (dir_.empty()) return;
  std::error_code ec;
  // A commit that failed half-way (a rename refused) leaves its journal,
  // which names this folder: it holds outputs moved aside and the staged
  // rest, so it stays for the next open to finish the commit.
  if (fs::exists(dir_.parent_path().parent_path() / kJournalName, ec)) return;
  fs::remove_all(dir_, ec);
}

Workspace::Staging Workspace::MakeStaging(const std::string& stage) {
  RequireWritable();
  static std::atomic<int> counter{0};
  const fs::path dir = root_ / kStagingName / fmt::format("{}-{}-{}", stage, ::getpid(), counter++);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) ThrowError("cannot create staging folder {}: {}", dir.string(), ec.message());
  return Staging(dir);
}

namespace {

nlohmann::json RecordJson(const StageRecord& record) {
  return {{"status", "done"},
          {"finished_at", record.finished_at.empty() ? UtcNowIso8601() : record.finished_at},
          {"seconds", record.seconds},
          {"flags", record.flags},
          {"inputs", record.inputs},
          {"results", record.results}};
}

void Rename(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  fs::create_directories(to.parent_path(), ec);
  fs::rename(from, to, ec);
  if (ec) ThrowError("cannot move {} to {}: {}", from.string(), to.string(), ec.message());
}

}  // namespace

void Workspace::CommitStage(const Staging& staging, const std::vector<fs::path>& relatives, const std::string& stage,
                            const StageRecord& record) {
  RequireWritable();
  nlohmann::json paths = nlohmann::json::array();
  for (const fs::path& relative : relatives) {
    CARF_ASSERT(relative.is_relative() && !relative.empty() && *relative.begin() != kReplacedName);
    if (!fs::exists(fs::symlink_status(staging.Path(relative)))) {
      throw InternalError("nothing staged at " + staging.Path(relative).string());
    }
    paths.push_back(relative.generic_string());
  }
  const nlohmann::json journal = {{"staging", fs::relative(staging.dir(), root_).generic_string()},
                                  {"paths", paths},
                                  {"stage", stage},
                                  {"record", RecordJson(record)}};
  WriteFileAtomic(root_ / kJournalName, journal.dump(2) + "\n");
  KillPoint("commit.journal");
  RollForward(journal);
}

// Each path: staged -> in place, the previous output moved to
// staging/.replaced/<path> first. Which of the two renames happened is read
// off the filesystem (the staged path exists until the second), so a
// journal interrupted anywhere is finished by running this again.
void Workspace::RollForward(const nlohmann::json& journal) {
  // Written atomically by CommitStage, so only a hand-edited file fails here.
  const bool valid = journal.is_object() && journal.contains("staging") && journal["staging"].is_string() &&
                     journal.contains("paths") && journal["paths"].is_array() && journal.contains("stage") &&
                     journal["stage"].is_string() && journal.contains("record") && journal["record"].is_object();
  bool paths_valid = valid;
  for (const auto& p : valid ? journal["paths"] : nlohmann::json::array()) paths_valid = paths_valid && p.is_string();
  if (!paths_valid) ThrowInput("{}: damaged commit journal", (root_ / kJournalName).string());
  const fs::path staging = root_ / journal.at("staging").get<std::string>();
  for (const auto& p : journal.at("paths")) {
    const fs::path relative = p.get<std::string>();
    const fs::path staged = staging / relative, target = root_ / relative;
    const fs::path replaced = staging / kReplacedName / relative;
    if (!fs::exists(fs::symlink_status(staged))) continue;  // moved already
    if (fs::exists(fs::symlink_status(target))) {
      Rename(target, replaced);
      KillPoint("commit.aside");
    }
    Rename(staged, target);
    KillPoint("commit.moved");
  }
  manifest_["stages"][journal.at("stage").get<std::string>()] = journal.at("record");
  SaveManifest();
  KillPoint("commit.recorded");
  std::error_code ec;
  fs::remove(root_ / kJournalName, ec);
  if (ec) ThrowError("cannot remove {}: {}", (root_ / kJournalName).string(), ec.message());
  fs::remove_all(staging, ec);  // the previous outputs, now replaced
}

void Workspace::RecordSuccess(const std::string& stage, const StageRecord& record) {
  RequireWritable();
  manifest_["stages"][stage] = RecordJson(record);
  SaveManifest();
}

void Workspace::RecordFailure(const std::string& stage, const std::string& message) {
  RequireWritable();
  auto& j = manifest_["stages"][stage];
  if (!j.is_object()) j = {{"status", "failed"}};
  j["last_failure"] = {{"at", UtcNowIso8601()}, {"message", message}};
  // Best effort: the failure being recorded may be a full disk, and its own
  // message is the one the user needs.
  try {
    SaveManifest();
  } catch (const Error& e) {
    log::Debug("could not record the failure of {}: {}", stage, e.what());
  }
}

void Workspace::SaveManifest() {
  RequireWritable();
  manifest_["updated_at"] = UtcNowIso8601();
  WriteFileAtomic(root_ / layout::kManifest, manifest_.dump(2) + "\n");
}

nlohmann::json Workspace::Entry(const std::string& key) const {
  const auto it = manifest_.find(key);
  return it == manifest_.end() ? nlohmann::json() : *it;
}

void Workspace::SetEntry(const std::string& key, nlohmann::json value) {
  CARF_ASSERT(key != "stages" && key != "format" && key != "version");
  RequireWritable();
  manifest_[key] = std::move(value);
  SaveManifest();
}

}  // namespace carf
