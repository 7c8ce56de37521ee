// carf_query: masks, heat maps and overlays of a trained referring field for
// any text, and the Gaussians it selects (docs/refer.md).
#include <algorithm>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/refer/query.h"

int main(int argc, char** argv) {
  return carf::RunApp("carf_query", [&]() -> int {
    CLI::App app{"Render the referring field of WS/field for free-form text: per view a mask (logit >= 0), a heat "
                 "map and an overlay; optionally the selected Gaussians as a PLY."};
    carf::CommonFlags common;
    carf::refer::QueryOptions o;
    std::string workspace, views, camera, out, ply, text_model;
    bool test_views = false, train_views = false, no_images = false;
    app.add_option("-w,--workspace", workspace, "Workspace with a trained field")->required();
    auto* t = app.add_option("-t,--text", o.texts, "Query text (repeatable; any text, trained or not)");
    auto* all = app.add_flag("--all-queries", o.all_queries,
                             "Every query the field was trained on; without --out this is the render stage: WS/renders/, "
                             "recorded in workspace.json and skipped when up to date");
    t->excludes(all);
    auto* v = app.add_option("--views", views, "Comma-separated image names (or names without extension)");
    auto* tv = app.add_flag("--test-views", test_views, "The workspace's test views (the default)");
    auto* trv = app.add_flag("--train-views", train_views, "The workspace's training views");
    auto* c = app.add_option("--camera", camera, "A COLMAP cameras.txt (PINHOLE/SIMPLE_PINHOLE) with images.txt beside it");
    v->excludes(tv)->excludes(trv)->excludes(c);
    tv->excludes(trv)->excludes(c);
    trv->excludes(c);
    app.add_option("--out", out, "Output folder (default WS/query)");
    app.add_option("--export-ply", ply, "Write the Gaussians the query selects (Inria PLY)");
    app.add_option("--text-model", text_model, "Text model folder (must be the one the field was trained with)");
    app.add_option("--unseen-text", o.unseen_text,
                   "How text no query was trained on is answered: object (as a trained phrasing of the object it "
                   "refers to, read against the phrasings and the objects' colour, size and place; named in a log "
                   "line), words (of the object whose phrasings it is closest to) or field (the field's own text "
                   "branch; not for a lift)")
        ->check(CLI::IsMember({"object", "words", "field"}))
        ->capture_default_str();
    app.add_flag("--no-images", no_images, "Print the area fractions only");
    app.add_flag("--force", o.force, "Render stage: rerun even when up to date");
    app.add_flag("--check", o.check, "Render stage: print whether it is up to date (exit 0) or would run and why (exit 3)");
    common.Add(app);
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    common.Apply();
    o.workspace = workspace;
    std::string item;
    for (char ch : views + ",") {
      if (ch == ',') {
        if (!item.empty()) o.views.push_back(item);
        item.clear();
      } else {
        item.push_back(ch);
      }
    }
    o.train_views = train_views;
    o.camera_file = camera;
    o.out_dir = out;
    o.export_ply = ply;
    o.text_model_dir = text_model;
    o.write_images = !no_images;
    const carf::refer::QueryResult r = carf::refer::RunQuery(o);
    if (r.up_to_date) {
      std::cout << "render: up to date; renders in " << r.out_dir.string() << "\n";
      return 0;
    }
    if (o.all_queries) {
      // Every trained query: one line, the rows are in index.csv.
      std::cout << fmt::format("render: {} renders of {} queries in {} (index.csv)\n", r.rows.size(),
                               r.rows.size() / std::max<size_t>(1, r.views), r.out_dir.string());
      return 0;
    }
    for (const auto& row : r.rows) {
      std::cout << fmt::format("{}\t{}\tarea {:.4f}\tmax logit {:.3f}\t{}\n", row.query_id, row.view, row.area_fraction,
                               row.max_logit, row.text);
    }
    for (const auto& [path, count] : r.exported) std::cout << fmt::format("exported {} Gaussians to {}\n", count, path.string());
    if (o.write_images) std::cout << "renders in " << r.out_dir.string() << "\n";
    return 0;
  });
}
