#include "carf/core/test_split.h"

#include <algorithm>
#include <map>
#include <set>
#include <sstream>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/log.h"

namespace carf {

namespace {

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

std::string Stem(const std::string& name) {
  const size_t slash = name.find_last_of('/');
  const size_t dot = name.find_last_of('.');
  return dot == std::string::npos || (slash != std::string::npos && dot < slash) ? name : name.substr(0, dot);
}

}  // namespace

std::vector<std::string> ReadViewList(const std::filesystem::path& file) {
  std::istringstream in(ReadFile(file));
  std::vector<std::string> names;
  std::string line;
  while (std::getline(in, line)) {
    line = Trim(line);
    if (line.empty() || line[0] == '#') continue;
    names.push_back(line);
  }
  if (names.empty()) ThrowInput("{}: no image names (one a line)", file.string());
  return names;
}

TestSplit ResolveTestSplit(Workspace& ws, const std::vector<std::string>& names, const std::filesystem::path& file,
                           bool force, int default_every) {
  std::vector<std::string> sorted = names;
  std::sort(sorted.begin(), sorted.end());
  std::map<std::string, std::string> by_key;  // name and unique stem -> name
  std::map<std::string, int> stem_count;
  for (const std::string& n : sorted) ++stem_count[Stem(n)];
  for (const std::string& n : sorted) {
    by_key[n] = n;
    if (stem_count[Stem(n)] == 1) by_key.emplace(Stem(n), n);
  }
  TestSplit split;
  const nlohmann::json record = ws.Entry("split");
  std::vector<std::string> recorded;
  if (record.is_object() && record.contains("test_views")) {
    try {
      recorded = record["test_views"].get<std::vector<std::string>>();
    } catch (const nlohmann::json::exception&) {
      ThrowInput("{}: the recorded split is damaged", ws.Path("workspace.json").string());
    }
  }
  if (!file.empty()) {
    std::set<std::string> chosen;
    for (const std::string& entry : ReadViewList(file)) {
      const auto it = by_key.find(entry);
      if (it == by_key.end()) ThrowInput("{}: '{}' is not an image of the workspace's model", file.string(), entry);
      chosen.insert(it->second);
    }
    if (chosen.size() == sorted.size()) ThrowInput("{}: every image would be a test view", file.string());
    split.test_views.assign(chosen.begin(), chosen.end());
    split.source = file.string();
    if (!recorded.empty() && recorded != split.test_views && !force) {
      ThrowInput("--test-views {} ({} views) differs from the split recorded in workspace.json ({} views from {}); "
                 "pass --force to re-split (stages trained on the old split rerun)",
                 file.string(), split.test_views.size(), recorded.size(), record.value("source", "?"));
    }
    if (ws.writable() && recorded != split.test_views) {
      ws.SetEntry("split", {{"test_views", split.test_views}, {"source", split.source},
                            {"recorded_at", UtcNowIso8601()}});
      if (!recorded.empty()) log::Warn("re-split: {} test views from {} replace the recorded ones", split.test_views.size(), split.source);
    }
    split.recorded = ws.writable() || recorded == split.test_views;
    return split;
  }
  if (!recorded.empty()) {
    for (const std::string& n : recorded) {
      if (!std::binary_search(sorted.begin(), sorted.end(), n)) {
        ThrowInput("workspace.json: recorded test view '{}' is not an image of the model", n);
      }
    }
    split.test_views = recorded;
    std::sort(split.test_views.begin(), split.test_views.end());
    split.source = "workspace.json";
    split.recorded = true;
    return split;
  }
  for (size_t i = 0; default_every > 0 && i < sorted.size(); i += static_cast<size_t>(default_every)) {
    split.test_views.push_back(sorted[i]);
  }
  split.source = fmt::format("every {}th image by name", default_every);
  return split;
}

}  // namespace carf
