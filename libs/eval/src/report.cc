#include "carf/eval/report.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include <fmt/format.h>

namespace carf::eval {

std::string HtmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::vector<ReportCurve> ReadTrainingCurves(const std::string& log_csv) {
  std::istringstream in(log_csv);
  std::string line;
  if (!std::getline(in, line)) return {};
  std::vector<std::string> header;
  {
    std::istringstream h(line);
    std::string cell;
    while (std::getline(h, cell, ',')) header.push_back(cell);
  }
  const std::vector<std::string> wanted = {"loss", "l_2view", "l_con"};
  std::vector<ReportCurve> curves;
  std::vector<int> column;
  for (const std::string& w : wanted) {
    const auto it = std::find(header.begin(), header.end(), w);
    if (it == header.end()) continue;
    curves.push_back({w, {}});
    column.push_back(static_cast<int>(it - header.begin()));
  }
  while (std::getline(in, line)) {
    std::vector<double> cells;
    std::istringstream r(line);
    std::string cell;
    bool ok = true;
    while (std::getline(r, cell, ',')) {
      try {
        cells.push_back(std::stod(cell));
      } catch (...) {
        ok = false;
      }
    }
    if (!ok || cells.size() != header.size()) continue;  // a torn or foreign row is left out of the plot
    for (size_t c = 0; c < curves.size(); ++c) curves[c].points.emplace_back(cells[0], cells[column[c]]);
  }
  curves.erase(std::remove_if(curves.begin(), curves.end(), [](const ReportCurve& c) { return c.points.empty(); }),
               curves.end());
  return curves;
}

namespace {

constexpr const char* kStyle = R"(<style>
body{font-family:system-ui,sans-serif;margin:24px;color:#222}
table{border-collapse:collapse;margin:8px 0 20px}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
td:first-child,th:first-child,td.t,th.t{text-align:left}
.views{display:flex;flex-wrap:wrap;gap:12px}
.view{border:1px solid #ddd;padding:6px}
.view img{width:160px;margin-right:2px;image-rendering:pixelated}
.bad{color:#b00}
h2{margin-top:32px}
</style>)";

// Sets data-images-ok / data-images-broken / data-script-error on <body> once the page has loaded.
constexpr const char* kSelfCheck = R"(<script>
window.addEventListener('error',function(e){if(e.target===window)document.body.dataset.scriptError=String(e.message);},true);
window.addEventListener('load',function(){var ok=0,bad=[];for(var im of document.images){if(im.complete&&im.naturalWidth>0)ok++;else bad.push(im.getAttribute('src'));}
document.body.dataset.imagesOk=ok;document.body.dataset.imagesBroken=bad.length;if(bad.length)document.body.dataset.brokenFirst=bad[0];});
</script>)";

std::string Num(double v, int digits = 3) { return std::isfinite(v) ? fmt::format("{:.{}f}", v, digits) : "–"; }

std::string CurvesSvg(const std::vector<ReportCurve>& curves) {
  if (curves.empty()) return "<p>No training log.</p>";
  const double w = 640, h = 240, pad = 36;
  double x0 = 1e300, x1 = -1e300, y0 = 0, y1 = -1e300;
  for (const ReportCurve& c : curves) {
    for (const auto& [x, y] : c.points) {
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      if (std::isfinite(y)) y1 = std::max(y1, y);
    }
  }
  if (!(x1 > x0)) x1 = x0 + 1;
  if (!(y1 > y0)) y1 = y0 + 1;
  static const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c"};
  std::string svg = fmt::format("<svg xmlns='http://www.w3.org/2000/svg' width='{}' height='{}'>", w, h);
  svg += fmt::format("<rect x='{}' y='{}' width='{}' height='{}' fill='none' stroke='#999'/>", pad, 8, w - pad - 8, h - pad - 8);
  svg += fmt::format("<text x='{}' y='{}' font-size='11'>step {:.0f}</text><text x='{}' y='{}' font-size='11' text-anchor='end'>{:.0f}</text>",
                     pad, h - 12, x0, w - 8, h - 12, x1);
  svg += fmt::format("<text x='2' y='16' font-size='11'>{:.3g}</text><text x='2' y='{}' font-size='11'>0</text>", y1, h - pad);
  for (size_t c = 0; c < curves.size(); ++c) {
    std::string pts;
    for (const auto& [x, y] : curves[c].points) {
      if (!std::isfinite(y)) continue;
      const double px = pad + (x - x0) / (x1 - x0) * (w - pad - 8);
      const double py = (h - pad) - (y - y0) / (y1 - y0) * (h - pad - 8);
      pts += fmt::format("{:.1f},{:.1f} ", px, py);
    }
    svg += fmt::format("<polyline fill='none' stroke='{}' stroke-width='1.5' points='{}'/>", kColours[c % 3], pts);
    svg += fmt::format("<text x='{}' y='{}' font-size='12' fill='{}'>{}</text>", w - 120, 24 + 14 * c, kColours[c % 3],
                       HtmlEscape(curves[c].name));
  }
  return svg + "</svg>";
}

std::string SummaryTable(const nlohmann::json& s) {
  if (!s.is_object()) return "";
  std::string t = "<table><tr><th>measure</th><th>value</th></tr>";
  auto row = [&](const std::string& name, const nlohmann::json& v) {
    if (v.is_null()) return;
    t += fmt::format("<tr><td>{}</td><td>{}</td></tr>", HtmlEscape(name), v.is_number_float() ? Num(v.get<double>()) : HtmlEscape(v.dump()));
  };
  const nlohmann::json f = s.value("field", nlohmann::json::object());
  row("mIoU over queries (field, " + s.value("views", std::string("test")) + " views)", f.value("miou_queries", nlohmann::json()));
  row("mIoU over objects (field)", f.value("miou_objects", nlohmann::json()));
  const nlohmann::json levels = f.value("miou_by_level", nlohmann::json::object());  // outlives the loop
  for (const auto& [level, v] : levels.items()) row("mIoU, " + level + " queries", v);
  row("scored (query, view)", f.value("scored", nlohmann::json()));
  row("skipped: no ground truth", f.value("skipped_no_truth", nlohmann::json()));
  row("skipped: empty ground truth", f.value("skipped_empty_truth", nlohmann::json()));
  row("mean predicted area where the object is absent", f.value("false_positive_area", nlohmann::json()));
  const nlohmann::json u = s.value("unseen", nlohmann::json::object());
  row("mIoU over unseen phrasings (" + u.value("queries_scored", nlohmann::json(0)).dump() + " queries)",
      u.value("miou_queries", nlohmann::json()));
  const nlohmann::json p = s.value("pseudo_masks", nlohmann::json::object());
  row("mIoU over queries (pseudo masks, training views)", p.value("miou_queries", nlohmann::json()));
  const nlohmann::json c = s.value("cross_view", nlohmann::json::object());
  row("GV-IoU (top " + Num(c.value("top_k", 0.0), 2) + ")", c.value("gv_iou", nlohmann::json()));
  row("Pearson ρ of per-Gaussian responses", c.value("pearson", nlohmann::json()));
  row("view pairs", c.value("pairs", nlohmann::json()));
  return t + "</table>";
}

std::string QueryTable(const ReportInput& in) {
  std::string t = "<table><tr><th>query</th><th class='t'>text</th><th class='t'>object</th><th class='t'>level</th><th>views</th><th>mIoU</th>"
                  "<th>precision</th><th>recall</th><th>pseudo mIoU</th><th>GV-IoU</th><th>ρ</th></tr>";
  std::vector<const QueryInfo*> order;
  for (const QueryInfo& q : in.queries) order.push_back(&q);
  auto miou = [&](const QueryInfo* q) {
    const auto it = in.field.find(q->id);
    return it == in.field.end() ? 2.0 : it->second.miou;  // unscored last
  };
  std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return miou(a) < miou(b); });
  for (const QueryInfo* q : order) {
    const auto f = in.field.find(q->id);
    const auto p = in.pseudo.find(q->id);
    const auto c = in.pairs.find(q->id);
    const bool scored = f != in.field.end();
    t += fmt::format("<tr><td><a href='#{0}'>{0}</a></td><td class='t'>{1}</td><td class='t'>{2}</td><td class='t'>{3}</td><td>{4}</td><td{5}>{6}</td>"
                     "<td>{7}</td><td>{8}</td><td>{9}</td><td>{10}</td><td>{11}</td></tr>",
                     HtmlEscape(q->id), HtmlEscape(q->text), HtmlEscape(q->object), LanguageLevelName(q->level),
                     scored ? f->second.views : 0, scored && f->second.miou < 0.5 ? " class='bad'" : "",
                     scored ? Num(f->second.miou) : "not scored", scored ? Num(f->second.precision) : "–",
                     scored ? Num(f->second.recall) : "–", p != in.pseudo.end() ? Num(p->second.miou) : "–",
                     c != in.pairs.end() ? Num(c->second.gv_iou) : "–", c != in.pairs.end() ? Num(c->second.pearson) : "–");
  }
  return t + "</table>";
}

std::string PoseTable(const PoseAlignment& a) {
  std::string t = fmt::format(
      "<h2>Pose accuracy</h2><p>{} of {} reference images registered ({:.1f}%); scale {:.4g}; median rotation error "
      "{:.3f}°, median position error {:.4g} ({:.2f}% of the extent {:.4g}).</p>",
      a.images.size(), a.reference_images, 100 * a.registered_fraction(), a.scale, a.median_rotation_deg,
      a.median_position, 100 * a.median_position_rel, a.extent);
  t += "<table><tr><th>image</th><th>rotation (°)</th><th>position</th></tr>";
  for (const ImagePoseError& e : a.images) {
    t += fmt::format("<tr><td>{}</td><td>{:.3f}</td><td>{:.4g}</td></tr>", HtmlEscape(e.name), e.rotation_deg, e.position);
  }
  return t + "</table>";
}

std::string ViewGallery(const ReportInput& in) {
  std::map<std::string, std::vector<const ReportView*>> by_query;
  for (const ReportView& v : in.views) by_query[v.query].push_back(&v);
  std::string out;
  std::vector<const QueryInfo*> order;
  for (const QueryInfo& q : in.queries) {
    if (by_query.count(q.id)) order.push_back(&q);
  }
  auto miou = [&](const QueryInfo* q) { return in.field.count(q->id) ? in.field.at(q->id).miou : 2.0; };
  std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return miou(a) < miou(b); });
  for (const QueryInfo* q : order) {
    std::vector<const ReportView*> views = by_query[q->id];
    std::stable_sort(views.begin(), views.end(), [](auto a, auto b) { return a->iou < b->iou; });
    out += fmt::format("<h3 id='{0}'>{0}: “{1}” <small>({2}, {3})</small></h3><div class='views'>", HtmlEscape(q->id),
                       HtmlEscape(q->text), HtmlEscape(q->object), LanguageLevelName(q->level));
    for (const ReportView* v : views) {
      out += fmt::format("<div class='view'><div>{} — IoU {} (P {} / R {})</div>", HtmlEscape(v->view), Num(v->iou),
                         Num(v->precision), Num(v->recall));
      for (const auto& [src, alt] : {std::pair{v->photo, "photo"}, {v->truth, "ground truth"}, {v->predicted, "our mask"}, {v->heat, "logit heat map"}}) {
        out += fmt::format("<img src='{}' alt='{}' title='{}'>", HtmlEscape(src), alt, alt);
      }
      out += "</div>";
    }
    out += "</div>";
  }
  return out;
}

}  // namespace

std::string RenderReportHtml(const ReportInput& in) {
  std::string html = "<!DOCTYPE html><html><head><meta charset='utf-8'><title>" + HtmlEscape(in.title) + "</title>";
  html += kStyle;
  html += kSelfCheck;
  html += "</head><body><h1>" + HtmlEscape(in.title) + "</h1>";
  html += "<p>Masks are the rendered logit ≥ 0; per view: photo, ground truth (green), our mask (red), logit heat map. "
          "Queries and views are sorted worst first.</p>";
  html += "<h2>Summary</h2>" + SummaryTable(in.summary);
  html += "<h2>Queries</h2>" + QueryTable(in);
  html += "<h2>Training curves</h2>" + CurvesSvg(in.curves);
  if (in.poses) html += PoseTable(*in.poses);
  if (!in.views.empty()) html += "<h2>Views</h2>" + ViewGallery(in);
  html += "</body></html>\n";
  return html;
}

}  // namespace carf::eval
