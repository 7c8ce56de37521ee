#include "carf/masks/queries.h"

#include <cctype>
#include <fstream>
#include <istream>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::masks {

namespace {

std::string Trim(const std::string& s) {
  const char* ws = " \t\r\n\v\f";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string::npos) return {};
  const size_t e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

std::vector<std::string> SplitTabs(const std::string& line) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t tab = line.find('\t', start);
    out.push_back(line.substr(start, tab == std::string::npos ? std::string::npos : tab - start));
    if (tab == std::string::npos) break;
    start = tab + 1;
  }
  return out;
}

void Validate(const std::vector<Query>& queries, const std::string& source) {
  std::set<std::string> ids;
  for (const Query& q : queries) {
    if (!IsValidQueryId(q.id)) {
      ThrowInput("{}: invalid query id '{}' (use letters, digits, '_', '-', '.')", source, q.id);
    }
    if (!ids.insert(q.id).second) ThrowInput("{}: duplicate query id '{}'", source, q.id);
    if (q.text.empty()) ThrowInput("{}: query '{}' has an empty text", source, q.id);
  }
}

}  // namespace

std::string FoldQueryText(const std::string& s) {
  std::string out = Trim(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string GeneratedQueryId(size_t index) { return fmt::format("q{:03d}", index); }

bool IsValidQueryId(const std::string& id) {
  if (id.empty() || id == "." || id == "..") return false;
  for (char c : id) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) return false;
  }
  return true;
}

bool IsValidUtf8(const std::string& s) {
  size_t i = 0;
  while (i < s.size()) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    int extra = 0;
    uint32_t cp = 0;
    if (c < 0x80) { ++i; continue; }
    if ((c & 0xE0) == 0xC0) { extra = 1; cp = c & 0x1F; }
    else if ((c & 0xF0) == 0xE0) { extra = 2; cp = c & 0x0F; }
    else if ((c & 0xF8) == 0xF0) { extra = 3; cp = c & 0x07; }
    else return false;
    if (i + extra >= s.size()) return false;
    for (int k = 1; k <= extra; ++k) {
      const unsigned char d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (d & 0x3F);
    }
    // Overlong forms, surrogates and values past U+10FFFF are not UTF-8.
    if ((extra == 1 && cp < 0x80) || (extra == 2 && cp < 0x800) || (extra == 3 && cp < 0x10000) ||
        (cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF) {
      return false;
    }
    i += extra + 1;
  }
  return true;
}

QuerySet::QuerySet(std::vector<Query> queries) : queries_(std::move(queries)) { Validate(queries_, "queries"); }

const Query* QuerySet::Find(const std::string& id) const {
  for (const Query& q : queries_) {
    if (q.id == id) return &q;
  }
  return nullptr;
}

const Query* QuerySet::FindByText(const std::string& text) const {
  const std::string key = FoldQueryText(text);
  const Query* found = nullptr;
  for (const Query& q : queries_) {
    if (FoldQueryText(q.text) == key) {
      if (found) return nullptr;  // ambiguous
      found = &q;
    }
  }
  return found;
}

nlohmann::json QuerySet::ToJson() const {
  nlohmann::json list = nlohmann::json::array();
  for (const Query& q : queries_) {
    list.push_back({{"id", q.id},
                    {"text", q.text},
                    {"object", q.object ? nlohmann::json(*q.object) : nlohmann::json(nullptr)},
                    {"token_ids", nullptr},
                    {"embedding", nullptr}});
  }
  return {{"format", "carf-queries"}, {"version", 1}, {"queries", list}};
}

QuerySet ParseQueriesText(std::istream& in, const std::string& source) {
  std::vector<Query> queries;
  std::set<std::string> ids;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::string where = fmt::format("{}:{}", source, line_no);
    if (!IsValidUtf8(line)) ThrowInput("{}: not valid UTF-8", where);
    Query q;
    if (line.find('\t') == std::string::npos) {
      q.id = GeneratedQueryId(queries.size());
      q.text = trimmed;
    } else {
      const std::vector<std::string> cols = SplitTabs(line);
      if (cols.size() > 3) ThrowInput("{}: expected id<TAB>text[<TAB>object], found {} columns", where, cols.size());
      q.id = Trim(cols[0]);
      q.text = Trim(cols[1]);
      if (cols.size() == 3 && !Trim(cols[2]).empty()) q.object = Trim(cols[2]);
    }
    if (!IsValidQueryId(q.id)) {
      ThrowInput("{}: invalid query id '{}' (use letters, digits, '_', '-', '.')", where, q.id);
    }
    if (q.text.empty()) ThrowInput("{}: query '{}' has an empty text", where, q.id);
    if (!ids.insert(q.id).second) ThrowInput("{}: duplicate query id '{}'", where, q.id);
    queries.push_back(std::move(q));
  }
  if (in.bad()) ThrowInput("{}: read error", source);
  if (queries.empty()) ThrowInput("{}: no queries (only comments or blank lines)", source);
  return QuerySet(std::move(queries));
}

QuerySet ReadQueriesFile(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) ThrowInput("{}: queries file not found", path.string());
  std::istringstream in(ReadFile(path));
  return ParseQueriesText(in, path.string());
}

QuerySet ParseQueriesJson(const nlohmann::json& j, const std::string& source) {
  // value("format", "") would throw a JSON type error for a non-string format.
  if (!j.is_object() || !j.contains("format") || j["format"] != "carf-queries" || !j.contains("queries") ||
      !j["queries"].is_array()) {
    ThrowInput("{}: not a carf-queries file", source);
  }
  std::vector<Query> queries;
  for (const auto& e : j["queries"]) {
    if (!e.is_object() || !e.contains("id") || !e["id"].is_string() || !e.contains("text") || !e["text"].is_string()) {
      ThrowInput("{}: every query needs a string id and text", source);
    }
    Query q{e["id"].get<std::string>(), e["text"].get<std::string>(), std::nullopt};
    if (e.contains("object") && e["object"].is_string()) q.object = e["object"].get<std::string>();
    queries.push_back(std::move(q));
  }
  Validate(queries, source);
  return QuerySet(std::move(queries));
}

}  // namespace carf::masks
