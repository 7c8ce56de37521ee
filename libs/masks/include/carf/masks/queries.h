// Referring queries: parsing queries.txt and the workspace's queries.json.
//
// queries.txt (design notes §8), UTF-8, one query per line:
//   id<TAB>text[<TAB>object]    explicit id; the optional third column names
//                               the target object, so several phrasings of one
//                               object are known positives of each other
//   text                        a line without a tab: the id is generated
//                               (q000, q001, ... by position among all queries)
//   # comment / blank line      ignored (a leading UTF-8 BOM is skipped)
// Ids are [A-Za-z0-9_.-]+ (they name folders under masks/), unique. Text is
// trimmed and must be non-empty and valid UTF-8.
//
// queries.json (written by carf_import_masks):
//   {"format": "carf-queries", "version": 1,
//    "queries": [{"id": "q000", "text": "...", "object": "obj00" | null,
//                 "token_ids": null, "embedding": null}]}
// token_ids and embedding are filled by the text stage (text_cache/<key>.bin).
#pragma once

#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace carf::masks {

struct Query {
  std::string id;
  std::string text;
  std::optional<std::string> object;  // target object id, when known
};

class QuerySet {
 public:
  QuerySet() = default;
  explicit QuerySet(std::vector<Query> queries);  // validates (InputError)

  const std::vector<Query>& queries() const { return queries_; }
  size_t size() const { return queries_.size(); }
  bool empty() const { return queries_.empty(); }
  // nullptr when absent.
  const Query* Find(const std::string& id) const;
  // The unique query whose text equals `text` (trimmed, ASCII case-folded), or nullptr.
  const Query* FindByText(const std::string& text) const;

  nlohmann::json ToJson() const;

 private:
  std::vector<Query> queries_;
};

// Trimmed and ASCII case-folded: how query texts are compared (FindByText, ground truth, inference).
std::string FoldQueryText(const std::string& text);

// Parses queries.txt content; `source` names the file in error messages
// ("queries.txt:7: duplicate query id 'q001'").
QuerySet ParseQueriesText(std::istream& in, const std::string& source);
QuerySet ReadQueriesFile(const std::filesystem::path& path);

// Reads a queries.json written by ToJson() (InputError naming the file).
QuerySet ParseQueriesJson(const nlohmann::json& j, const std::string& source);

// The generated id of the i-th query ("q000").
std::string GeneratedQueryId(size_t index);

// True for ids made of [A-Za-z0-9_.-] that are not "." or "..".
bool IsValidQueryId(const std::string& id);

// True when `s` is well-formed UTF-8.
bool IsValidUtf8(const std::string& s);

}  // namespace carf::masks
