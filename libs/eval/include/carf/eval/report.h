// eval/report.html: one self-contained page (pictures beside it in
// report_files/, referenced relatively): the metric tables, the training
// curves as inline SVG, and per query its evaluated views worst first
// (photo, ground truth, our mask, heat map). A few lines of script record on
// <body> whether every picture loaded and whether a script error happened
// (data-images-ok / data-images-broken / data-script-error), which the
// headless-browser test reads back.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/eval/pose_alignment.h"
#include "carf/eval/scores.h"

namespace carf::eval {

struct ReportView {
  std::string query, view;
  double iou = 0, precision = 0, recall = 0;
  std::string photo, truth, predicted, heat;  // paths relative to the page
};

struct ReportCurve {
  std::string name;
  std::vector<std::pair<double, double>> points;  // (step, value)
};

struct ReportInput {
  std::string title;
  nlohmann::json summary;  // summary.json, shown as the headline table
  std::vector<QueryInfo> queries;
  std::map<std::string, QueryAggregate> field, pseudo;
  std::map<std::string, PairAggregate> pairs;
  std::vector<ReportView> views;
  std::vector<ReportCurve> curves;
  const PoseAlignment* poses = nullptr;
};

std::string RenderReportHtml(const ReportInput& input);

// Curves of field/log.csv (loss, l_2view, l_con against step); empty when the text has no rows.
std::vector<ReportCurve> ReadTrainingCurves(const std::string& log_csv);

// & < > " escaped.
std::string HtmlEscape(const std::string& s);

}  // namespace carf::eval
