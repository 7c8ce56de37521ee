// carf_bench_refer: scores a trained field against ground-truth object masks
// (what carf_synth writes under ground_truth/instance_masks/<object>/), for
// scripts/bench_refer.sh: IoU per (query, test view) at logit >= 0, mIoU over
// queries, and beside it the IoU of the pseudo masks themselves on the
// training views (the labels the field learnt from). Ground truth is in the
// original image frame and is warped into the undistorted frame as the masks
// importer does. (query, view) pairs whose ground truth is empty are skipped.
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/workspace.h"
#include "carf/masks/mask_io.h"
#include "carf/masks/workspace_images.h"
#include "carf/refer/field_io.h"
#include "carf/refer/query.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Scores {
  std::map<std::string, std::vector<double>> per_query;  // id -> IoU per view
  double MeanOverQueries() const {
    double s = 0;
    size_t n = 0;
    for (const auto& [id, v] : per_query) {
      if (v.empty()) continue;
      double q = 0;
      for (double x : v) q += x;
      s += q / static_cast<double>(v.size());
      ++n;
    }
    return n ? s / static_cast<double>(n) : 0.0;
  }
  size_t Count() const {
    size_t n = 0;
    for (const auto& [id, v] : per_query) n += v.size();
    return n;
  }
};

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_bench_refer", [&]() -> int {
    CLI::App app{"Score a trained referring field against ground-truth object masks"};
    std::string workspace, gt, json_out;
    app.add_option("-w,--workspace", workspace, "Workspace with a trained field")->required();
    app.add_option("--ground-truth", gt, "Folder with instance_masks/<object>/<image>.png")->required();
    app.add_option("--json", json_out, "Write the scores here");
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    const carf::Workspace ws = carf::Workspace::Open(workspace, carf::Workspace::Mode::kReadOnly);
    const carf::refer::FieldFiles field = carf::refer::ReadField(ws.Path("field"));
    const carf::masks::WorkspaceImages images = carf::masks::WorkspaceImages::Load(ws.root());
    auto ground_truth = [&](const std::string& object, const std::string& image) -> std::optional<carf::masks::MaskImage> {
      const fs::path path = fs::path(gt) / "instance_masks" / object / (fs::path(image).replace_extension(".png"));
      if (!fs::is_regular_file(path)) return std::nullopt;
      const carf::masks::WorkspaceImage* wi = images.Find(image);
      if (!wi) return std::nullopt;
      return images.Warp(*wi).Apply(carf::masks::ReadMaskFile(path).mask);
    };
    std::vector<std::string> texts, ids, objects;
    for (const json& q : field.info["queries"]) {
      texts.push_back(q["text"]);
      ids.push_back(q["id"]);
      objects.push_back(q["object"]);
    }
    carf::refer::QueryOptions o;
    o.workspace = workspace;
    o.texts = texts;
    o.write_images = false;
    o.keep_masks = true;
    const carf::refer::QueryResult r = carf::refer::RunQuery(o);
    std::map<std::string, std::string> object_of;
    for (size_t i = 0; i < ids.size(); ++i) object_of[ids[i]] = objects[i];
    Scores field_scores, pseudo_scores;
    json rows = json::array();
    for (const auto& row : r.rows) {
      const auto truth = ground_truth(object_of[row.query_id], row.view);
      if (!truth || carf::masks::MaskArea(*truth) == 0) continue;
      const double iou = carf::masks::MaskIoU(row.mask, *truth);
      field_scores.per_query[row.query_id].push_back(iou);
      rows.push_back({{"query", row.query_id}, {"view", row.view}, {"iou", iou}});
    }
    // The pseudo masks of the training views against the same ground truth.
    const json manifest = json::parse(carf::ReadFile(ws.Path("masks/manifest.json")));
    std::set<std::string> test(field.info["split"]["test_views"].begin(), field.info["split"]["test_views"].end());
    for (const json& m : manifest["masks"]) {
      const std::string q = m["query"], image = m["image"];
      if (test.count(image) || !object_of.count(q)) continue;
      const auto truth = ground_truth(object_of[q], image);
      if (!truth || carf::masks::MaskArea(*truth) == 0) continue;
      const carf::masks::MaskImage pseudo = carf::masks::ReadMaskFile(ws.Path("masks") / m["file"].get<std::string>()).mask;
      pseudo_scores.per_query[q].push_back(carf::masks::MaskIoU(pseudo, *truth));
    }
    const double field_miou = field_scores.MeanOverQueries(), pseudo_miou = pseudo_scores.MeanOverQueries();
    std::cout << fmt::format("{:<34} {:>8} {:>10}\n", "masks", "mIoU", "(q, view)");
    std::cout << fmt::format("{:<34} {:>8.4f} {:>10}\n", "field, test views (logit >= 0)", field_miou, field_scores.Count());
    std::cout << fmt::format("{:<34} {:>8.4f} {:>10}\n", "pseudo masks, training views", pseudo_miou, pseudo_scores.Count());
    if (!json_out.empty()) {
      json per_query = json::object();
      for (const auto& [id, v] : field_scores.per_query) {
        double s = 0;
        for (double x : v) s += x;
        per_query[id] = {{"object", object_of[id]}, {"miou", s / static_cast<double>(v.size())}, {"views", v.size()}};
      }
      const json out = {{"field_test_miou", field_miou},
                        {"pseudo_train_miou", pseudo_miou},
                        {"field_pairs", field_scores.Count()},
                        {"pseudo_pairs", pseudo_scores.Count()},
                        {"per_query", per_query},
                        {"rows", rows}};
      carf::WriteFileAtomic(json_out, out.dump(2) + "\n");
    }
    return 0;
  });
}
