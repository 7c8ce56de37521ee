// The on-disk workspace shared by all stages (docs/workspace.md).
//
//   ws/workspace.json   manifest: format version, per-stage records
//   ws/.carf.lock       advisory lock held by the stage that writes
//   ws/.staging/        scratch folders of running stages (removed on exit)
//
// Rules: every file is replaced atomically; a stage builds its outputs in a
// staging folder and swaps them in only on success, so failures leave the
// previous valid state; opening for writing takes an exclusive lock so two
// stages cannot write one workspace at once; a non-empty folder that is not
// a workspace is refused rather than written into.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace carf {

namespace fs = std::filesystem;

inline constexpr int kWorkspaceFormatVersion = 1;

// Exclusive advisory lock (flock) on a file; released on destruction or when
// the process dies.
class FileLock {
 public:
  // Throws InputError when another process holds the lock.
  explicit FileLock(const fs::path& path);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

enum class StageStatus { kNone, kDone, kFailed };

// One stage's record in workspace.json:
//   {"status": "done", "finished_at": "...", "seconds": 12.3, "flags": {...},
//    "inputs": {"images": "fnv1a64:..."}, "results": {...},
//    "last_failure": {"at": "...", "message": "..."}}
struct StageRecord {
  StageStatus status = StageStatus::kNone;
  nlohmann::json flags = nlohmann::json::object();
  nlohmann::json inputs = nlohmann::json::object();
  nlohmann::json results = nlohmann::json::object();
  double seconds = 0.0;
  std::string finished_at;
};

class Workspace {
 public:
  enum class Mode {
    kCreate,    // create the folder when missing; lock for writing
    kExisting,  // must already be a workspace; lock for writing
    kReadOnly,  // must already be a workspace; no lock, no writes
  };

  static Workspace Open(const fs::path& root, Mode mode);

  Workspace(Workspace&&) noexcept;
  Workspace& operator=(Workspace&&) noexcept;
  ~Workspace();

  const fs::path& root() const { return root_; }
  fs::path Path(const fs::path& relative) const { return root_ / relative; }
  bool writable() const { return lock_ != nullptr; }

  const nlohmann::json& manifest() const { return manifest_; }
  StageRecord Stage(const std::string& stage) const;

  // True when the stage finished and recorded exactly these inputs and flags.
  bool IsUpToDate(const std::string& stage, const nlohmann::json& inputs,
                  const nlohmann::json& flags) const;
  // Why it is not: "never run", "last run failed", "flags changed: training.steps (2000 -> 3000)",
  // "input changed: gaussians"; "" when up to date (the stages' --check and the pipeline's plan say it).
  std::string WhyOutOfDate(const std::string& stage, const nlohmann::json& inputs,
                           const nlohmann::json& flags) const;

  // A fresh staging folder for `stage` inside the workspace (same filesystem,
  // so committing is a rename). Removed by the destructor of the returned
  // guard unless committed.
  class Staging {
   public:
    Staging(fs::path dir);
    ~Staging();
    Staging(Staging&&) noexcept;
    Staging(const Staging&) = delete;
    Staging& operator=(const Staging&) = delete;
    const fs::path& dir() const { return dir_; }
    fs::path Path(const fs::path& relative) const { return dir_ / relative; }

   private:
    fs::path dir_;
  };
  Staging MakeStaging(const std::string& stage);

  // Ends a successful stage run as one transaction: moves every
  // staging/<relative> (file or folder) over ws/<relative> and records
  // `record` for `stage`. A journal (ws/.commit.json: the staging folder,
  // the paths, the record) is written first; a process killed before it
  // leaves the previous outputs and record untouched, one killed after it is
  // finished by the next writer that opens the workspace (Open rolls the
  // journal forward), so the outputs and the record always change together.
  void CommitStage(const Staging& staging, const std::vector<fs::path>& relatives, const std::string& stage,
                   const StageRecord& record);

  // Records a successful stage run without outputs (atomic manifest rewrite);
  // every stage with outputs ends with CommitStage instead (tests set up records with this).
  void RecordSuccess(const std::string& stage, const StageRecord& record);
  // Records a failed attempt without touching the last successful record.
  void RecordFailure(const std::string& stage, const std::string& message);

  // Writes the manifest now (done by the Record* calls).
  void SaveManifest();

  // A top-level manifest entry other than the stage records (e.g. "split"):
  // null when absent; setting one rewrites the manifest atomically.
  nlohmann::json Entry(const std::string& key) const;
  void SetEntry(const std::string& key, nlohmann::json value);

 private:
  Workspace() = default;
  void RequireWritable() const;
  // Finishes the commit a journal describes (idempotent: every step checks
  // what is already done), then removes the journal.
  void RollForward(const nlohmann::json& journal);

  fs::path root_;
  nlohmann::json manifest_;
  std::unique_ptr<FileLock> lock_;
};

std::string StageStatusName(StageStatus s);

// Current UTC time as ISO 8601 ("2026-01-02T03:04:05Z").
std::string UtcNowIso8601();

}  // namespace carf
