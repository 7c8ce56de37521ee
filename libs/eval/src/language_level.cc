#include "carf/eval/language_level.h"

#include <cctype>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::eval {

namespace fs = std::filesystem;

const char* LanguageLevelName(LanguageLevel level) {
  switch (level) {
    case LanguageLevel::kNoun: return "noun";
    case LanguageLevel::kAttribute: return "attribute";
    case LanguageLevel::kSpatial: return "spatial";
  }
  return "?";
}

LanguageLevel LevelFromText(const std::string& text) {
  static const std::set<std::string> kArticles = {"the", "a", "an"};
  static const std::set<std::string> kSpatial = {
      "left",    "right",  "behind", "front",    "near",     "next",    "beside",  "between", "above",
      "below",   "under",  "on",     "top",      "over",     "beneath", "leftmost", "rightmost", "middle",
      "center",  "centre", "closest", "nearest", "farthest", "furthest"};
  std::vector<std::string> words;
  std::string w;
  auto flush = [&] {
    if (!w.empty() && !kArticles.count(w)) words.push_back(w);
    w.clear();
  };
  for (char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (std::isalnum(u) || u >= 0x80) w += static_cast<char>(std::tolower(u));
    else flush();
  }
  flush();
  for (const std::string& word : words) {
    if (kSpatial.count(word)) return LanguageLevel::kSpatial;
  }
  return words.size() <= 1 ? LanguageLevel::kNoun : LanguageLevel::kAttribute;
}

namespace {

LanguageLevel ParseLevel(const std::string& s, const std::string& where) {
  if (s == "noun") return LanguageLevel::kNoun;
  if (s == "attribute") return LanguageLevel::kAttribute;
  if (s == "spatial") return LanguageLevel::kSpatial;
  ThrowInput("{}: level must be noun, attribute or spatial, got '{}'", where, s);
}

std::map<std::string, LanguageLevel> ReadLevelsTsv(const fs::path& path) {
  std::ifstream in(path);
  if (!in) ThrowInput("{}: cannot read", path.string());
  std::map<std::string, LanguageLevel> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const size_t tab = line.find('\t');
    const std::string where = path.string() + ":" + std::to_string(n);
    if (tab == std::string::npos) ThrowInput("{}: expected id<TAB>level", where);
    if (line.substr(0, tab) == "id") continue;  // a header row
    out[line.substr(0, tab)] = ParseLevel(line.substr(tab + 1), where);
  }
  return out;
}

std::map<std::string, LanguageLevel> ReadSceneQueries(const fs::path& path) {
  const nlohmann::json j = ReadJsonFile(path);
  std::map<std::string, LanguageLevel> out;
  if (!j.is_array()) return out;  // another tool's queries.json: no levels
  for (const auto& q : j) {
    if (!q.is_object() || !q.contains("id") || !q["id"].is_string() || !q.contains("level")) continue;
    const std::string relation = q.value("relation", "none");
    LanguageLevel level = LanguageLevel::kAttribute;
    if (relation == "next_to" || relation == "between") level = LanguageLevel::kSpatial;
    else if (relation == "none" && q["level"].is_number_integer() && q["level"].get<int>() == 1) level = LanguageLevel::kNoun;
    out[q["id"].get<std::string>()] = level;
  }
  return out;
}

}  // namespace

std::map<std::string, LanguageLevel> ReadLevels(const fs::path& dir) {
  if (fs::is_regular_file(dir / "queries_levels.tsv")) return ReadLevelsTsv(dir / "queries_levels.tsv");
  if (fs::is_regular_file(dir / "queries.json")) return ReadSceneQueries(dir / "queries.json");
  return {};
}

}  // namespace carf::eval
