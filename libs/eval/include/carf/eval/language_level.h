// The language complexity of a query (paper §5.4): a noun alone, a noun with
// attributes, or a spatial relation to other objects. Levels come from the
// ground truth's own metadata when it has some (docs/eval.md), else a small
// rule on the text.
#pragma once

#include <filesystem>
#include <map>
#include <string>

namespace carf::eval {

enum class LanguageLevel { kNoun, kAttribute, kSpatial };

const char* LanguageLevelName(LanguageLevel level);  // "noun", "attribute", "spatial"

// The rule: words other than articles; a spatial word -> spatial; one word -> noun; else attribute.
LanguageLevel LevelFromText(const std::string& text);

// Query id -> level from DIR/queries_levels.tsv (id<TAB>noun|attribute|spatial)
// or else DIR/queries.json (carf_synth's metadata); empty when neither exists.
// InputError naming the file and line on a malformed row.
std::map<std::string, LanguageLevel> ReadLevels(const std::filesystem::path& ground_truth_dir);

}  // namespace carf::eval
