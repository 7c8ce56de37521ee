#include "carf/eval/unseen_queries.h"

#include <set>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::eval {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<UnseenQuery> CollectUnseenQueries(const json& field_info, const fs::path& queries_file,
                                              const masks::QuerySet& trained) {
  std::vector<UnseenQuery> out;
  std::set<std::string> ids;
  auto add = [&](masks::Query q, const std::string& source) {
    if (trained.Find(q.id)) {
      ThrowInput("{}: query '{}' is a trained query of the field; give unseen phrasings new ids", source, q.id);
    }
    if (!ids.insert(q.id).second) ThrowInput("{}: query '{}' is already an unseen query of this evaluation", source, q.id);
    out.push_back({std::move(q), source});
  };
  for (const json& q : field_info.value("held_out_queries", json::array())) {
    if (!q.is_object() || !q.contains("id") || !q["id"].is_string() || !q.contains("text") || !q["text"].is_string()) {
      ThrowInput("field/config.json: a held_out_queries entry lacks its id or text");
    }
    masks::Query query{q["id"].get<std::string>(), q["text"].get<std::string>(), std::nullopt};
    if (q.contains("object") && q["object"].is_string()) query.object = q["object"].get<std::string>();
    add(std::move(query), "held out");
  }
  if (!queries_file.empty()) {
    if (!fs::is_regular_file(queries_file)) ThrowInput("--queries {}: no such file", queries_file.string());
    const masks::QuerySet extra = masks::ReadQueriesFile(queries_file);
    for (const masks::Query& q : extra.queries()) add(q, queries_file.filename().string());
  }
  return out;
}

namespace {

const QueryInfo* InfoOf(const std::vector<QueryInfo>& infos, const std::string& id) {
  for (const QueryInfo& q : infos) {
    if (q.id == id) return &q;
  }
  return nullptr;
}

}  // namespace

json UnseenJson(const std::vector<UnseenQuery>& unseen, const std::vector<QueryInfo>& infos,
                const std::map<std::string, QueryAggregate>& scores) {
  std::map<std::string, std::pair<double, size_t>> by_source;
  json list = json::array();
  for (const UnseenQuery& u : unseen) {
    const auto it = scores.find(u.query.id);
    if (it == scores.end()) continue;
    auto& [sum, n] = by_source[u.source];
    sum += it->second.miou;
    ++n;
    const QueryInfo* info = InfoOf(infos, u.query.id);
    list.push_back({{"id", u.query.id}, {"text", u.query.text}, {"object", info ? info->object : u.query.id},
                    {"source", u.source}, {"views", it->second.views}, {"miou", it->second.miou}});
  }
  json sources = json::object();
  for (const auto& [source, v] : by_source) sources[source] = v.first / static_cast<double>(v.second);
  return {{"queries", unseen.size()},
          {"queries_scored", list.size()},
          {"miou_queries", MeanOverQueries(scores)},
          {"miou_objects", MeanOverObjects(scores, infos)},
          {"miou_by_source", sources},
          {"per_query", list}};
}

std::string UnseenCsv(const std::vector<UnseenQuery>& unseen, const std::vector<QueryInfo>& infos,
                      const std::map<std::string, QueryAggregate>& scores) {
  std::string csv = "query,text,object,source,views,miou,precision,recall\n";
  for (const UnseenQuery& u : unseen) {
    const QueryInfo* info = InfoOf(infos, u.query.id);
    const auto it = scores.find(u.query.id);
    const bool has = it != scores.end();
    auto num = [&](double v) { return has ? fmt::format("{:.6f}", v) : std::string(); };
    csv += fmt::format("{},{},{},{},{},{},{},{}\n", u.query.id, CsvField(u.query.text),
                       CsvField(info ? info->object : u.query.id), CsvField(u.source), has ? it->second.views : 0,
                       num(has ? it->second.miou : 0), num(has ? it->second.precision : 0),
                       num(has ? it->second.recall : 0));
  }
  return csv;
}

}  // namespace carf::eval
