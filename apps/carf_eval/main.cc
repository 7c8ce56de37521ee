// carf_eval: scores a trained referring field against ground-truth masks
// (IoU / precision / recall per query and view, cross-view GV-IoU and
// Pearson, the pseudo masks' own quality) and/or the reconstruction's poses
// against reference cameras; writes WS/eval/ with report.html (docs/eval.md).
#include <cstdlib>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/eval/evaluate.h"

namespace {

void PrintSummary(const nlohmann::json& s, const carf::eval::EvalResult& r) {
  if (s.contains("field")) {
    const auto& f = s["field"];
    std::cout << fmt::format("{:<44} {:>8}\n", "measure", "value");
    std::cout << fmt::format("{:<44} {:>8.4f}\n", fmt::format("mIoU over queries ({} views)", s.value("views", "test")),
                             f.value("miou_queries", 0.0));
    std::cout << fmt::format("{:<44} {:>8.4f}\n", "mIoU over objects", f.value("miou_objects", 0.0));
    for (const auto& [level, v] : f["miou_by_level"].items()) {
      std::cout << fmt::format("{:<44} {:>8.4f}\n", "mIoU, " + level + " queries", v.get<double>());
    }
    std::cout << fmt::format("{:<44} {:>8.4f}\n", "pseudo masks, training views", s["pseudo_masks"].value("miou_queries", 0.0));
    const auto& c = s["cross_view"];
    if (!c["gv_iou"].is_null()) {
      std::cout << fmt::format("{:<44} {:>8.4f}\n", fmt::format("GV-IoU (top {}, {} pairs)", c.value("top_k", 0.0), c.value("pairs", 0)),
                               c["gv_iou"].get<double>());
      std::cout << fmt::format("{:<44} {:>8.4f}\n", "Pearson of per-Gaussian responses", c["pearson"].get<double>());
    }
    std::cout << fmt::format("{:<44} {:>8}\n", "scored (query, view)", f.value("scored", 0));
    std::cout << fmt::format("{:<44} {:>8}\n", "skipped: no / empty ground truth",
                             fmt::format("{}/{}", f.value("skipped_no_truth", 0), f.value("skipped_empty_truth", 0)));
  }
  if (s.contains("unseen")) {
    const auto& u = s["unseen"];
    std::cout << fmt::format("{:<44} {:>8.4f}\n",
                             fmt::format("mIoU over unseen phrasings ({} of {} scored)", u.value("queries_scored", 0),
                                         u.value("queries", 0)),
                             u.value("miou_queries", 0.0));
  }
  if (s.contains("selection_3d")) {
    const auto& g = s["selection_3d"];
    std::cout << fmt::format("{:<44} {:>8}\n", fmt::format("3D selection, precision / recall ({} queries)", g.value("queries", 0)),
                             fmt::format("{:.3f} / {:.3f}", g.value("precision", 0.0), g.value("recall", 0.0)));
    std::cout << fmt::format("{:<44} {:>8.4f}\n", "3D selection, IoU of the Gaussians", g.value("iou", 0.0));
  }
  if (s.contains("poses")) {
    const auto& p = s["poses"];
    std::cout << fmt::format("poses: {} of {} registered, scale {:.4g}, median rotation error {:.3f} deg, median position "
                             "error {:.4g} ({:.2f}% of the extent)\n",
                             p.value("registered", 0), p.value("reference_images", 0), p.value("scale", 0.0),
                             p.value("median_rotation_deg", 0.0), p.value("median_position", 0.0),
                             100 * p.value("median_position_rel", 0.0));
  }
  std::cout << "report: " << (r.out_dir / "report.html").string() << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_eval", [&]() -> int {
    CLI::App app{"Evaluate the referring field of WS against ground-truth masks and/or the reconstruction against "
                 "reference poses; writes summary.json, per_query.csv, per_view.csv and report.html to WS/eval/."};
    carf::CommonFlags common;
    carf::eval::EvalOptions o;
    std::string workspace, gt, poses, out, queries, views = "test", text_model, robust = "cauchy";
    bool open = false;
    app.add_option("-w,--workspace", workspace, "Workspace with a trained field (and/or a sparse model)")->required();
    app.add_option("--ground-truth", gt,
                   "Ground-truth masks: instance_masks/<object>/, instances/, Ref-LERF json/+gt_mask/, LERF-OVS "
                   "label/<scene>/, or <query_id>/<image>.png");
    app.add_option("--reference-poses", poses, "A COLMAP model (bin or txt) with reference cameras for the pose check");
    app.add_option("--views", views, "Views to score: test (the recorded split), train or all")
        ->check(CLI::IsMember({"test", "train", "all"}))
        ->capture_default_str();
    app.add_option("--top-k", o.top_k, "Fraction of jointly visible Gaussians in the GV-IoU sets")->capture_default_str();
    app.add_option("--max-pairs", o.max_pairs, "View pairs of the cross-view analysis (largest overlap first)")->capture_default_str();
    app.add_option("--margin-3d", o.margin_3d,
                   "3D selection scores (ground truth with scene.json): a Gaussian belongs to an object within this "
                   "distance of its solid, in the ground truth's units")
        ->capture_default_str();
    app.add_option("--robust", robust, "Loss of the pose fit: huber or cauchy")
        ->check(CLI::IsMember({"huber", "cauchy"}))
        ->capture_default_str();
    app.add_option("--queries", queries,
                   "Further phrasings to score as unseen text (queries.txt format; the object column names the "
                   "ground truth's object); the field's held-out queries are scored as such without it");
    app.add_option("--unseen-text", o.unseen_text,
                   "How text no query was trained on is answered: object (as a trained phrasing of the object it "
                   "refers to, read against the phrasings and the objects' colour, size and place; named in a log "
                   "line), words (of the object whose phrasings it is closest to) or field (the field's own text "
                   "branch; not for a lift)")
        ->check(CLI::IsMember({"object", "words", "field"}))
        ->capture_default_str();
    app.add_option("--out", out, "Output folder (default WS/eval, recorded in workspace.json)");
    app.add_option("--text-model", text_model, "Text model folder (must be the one the field was trained with)");
    app.add_flag("--open", open, "Open the report in the desktop's browser when done");
    app.add_flag("--force", o.force, "Evaluate even when WS/eval is up to date");
    app.add_flag("--check", o.check,
                 "Print whether WS/eval is up to date (exit 0) or would be rewritten and why (exit 3); change nothing");
    common.Add(app);
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    common.Apply();
    o.workspace = workspace;
    o.ground_truth = gt;
    o.reference_poses = poses;
    o.out_dir = out;
    o.text_model_dir = text_model;
    o.queries_file = queries;
    o.views = views == "train" ? carf::refer::ViewChoice::kTrain
              : views == "all" ? carf::refer::ViewChoice::kAll
                               : carf::refer::ViewChoice::kTest;
    o.pose.loss = robust == "huber" ? carf::eval::RobustLoss::kHuber : carf::eval::RobustLoss::kCauchy;
    const carf::eval::EvalResult r = carf::eval::RunEval(o);
    PrintSummary(r.summary, r);
    if (open) {
      const std::string cmd = "xdg-open '" + (r.out_dir / "report.html").string() + "' >/dev/null 2>&1 &";
      if (std::system(cmd.c_str()) != 0) std::cerr << "carf_eval: could not open a browser; open the report by hand\n";
    }
    return 0;
  });
}
