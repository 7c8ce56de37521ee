// The train/test split every training stage honours (docs/workspace.md).
//
// `--test-views FILE` lists held-out image names, one a line (a name with or
// without its extension; `#` comments and blank lines skipped). The first
// stage that receives it records the split in workspace.json:
//   "split": {"test_views": [...], "source": "FILE", "recorded_at": "..."}
// Later stages use the recorded split; a different list is refused
// (InputError, exit 2) unless `force`, which records the new one (stages whose
// inputs fingerprint the split then rerun). Without a file or a record, every
// n-th image by sorted name is held out (the reference's "llffhold" rule).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/core/workspace.h"

namespace carf {

// InputError naming the file when unreadable or empty.
std::vector<std::string> ReadViewList(const std::filesystem::path& file);

struct TestSplit {
  std::vector<std::string> test_views;  // image names, sorted
  std::string source;                   // "FILE", "workspace.json" or "every 8th image"
  bool recorded = false;                // taken from or written to workspace.json
};

// `names`: the model's image names. `file` may be empty. Writes the record
// only when the workspace is writable and a file is given.
TestSplit ResolveTestSplit(Workspace& ws, const std::vector<std::string>& names, const std::filesystem::path& file,
                           bool force, int default_every = 8);

}  // namespace carf
