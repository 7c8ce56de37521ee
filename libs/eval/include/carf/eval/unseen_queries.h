// Phrasings the field was not trained on, scored as unseen text: the
// queries `carf_train --hold-out-queries` kept out (field/config.json
// "held_out_queries") and those of `carf_eval --queries FILE` (queries.txt
// format, the object column naming the ground truth's object). A field
// answers any text through its text model; the lift answers with its closest
// lifted query (docs/refer.md). Their scores are reported apart from the
// trained queries' (summary.json "unseen", unseen.csv), so the trained
// numbers stay comparable across runs.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/eval/scores.h"
#include "carf/masks/queries.h"

namespace carf::eval {

struct UnseenQuery {
  masks::Query query;
  std::string source;  // "held out" (by carf_train) or the --queries file's name
};

// The held-out queries of `field_info`, then those of `queries_file` (empty:
// none). InputError when an id is a trained query's, repeats, or the file
// does not parse.
std::vector<UnseenQuery> CollectUnseenQueries(const nlohmann::json& field_info, const std::filesystem::path& queries_file,
                                              const masks::QuerySet& trained);

// summary.json's "unseen": counts, mean IoU over queries and objects, the
// mean by source, and one entry per query (absent: no truth for it).
nlohmann::json UnseenJson(const std::vector<UnseenQuery>& unseen, const std::vector<QueryInfo>& infos,
                          const std::map<std::string, QueryAggregate>& scores);

// unseen.csv: query,text,object,source,views,miou,precision,recall.
std::string UnseenCsv(const std::vector<UnseenQuery>& unseen, const std::vector<QueryInfo>& infos,
                      const std::map<std::string, QueryAggregate>& scores);

}  // namespace carf::eval
