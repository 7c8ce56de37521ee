#include "carf/eval/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <set>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/image_write.h"
#include "carf/core/log.h"
#include "carf/core/fingerprint.h"
#include "carf/core/progress.h"
#include "carf/core/stage.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/eval/ground_truth.h"
#include "carf/eval/report.h"
#include "carf/eval/scores.h"
#include "carf/eval/selection_3d.h"
#include "carf/eval/unseen_queries.h"
#include "carf/masks/mask_io.h"
#include "carf/masks/workspace_images.h"
#include "carf/pairs/pairs_io.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/query_images.h"
#include "carf/synthscene/scene_geometry.h"

namespace carf::eval {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr std::array<float, 3> kTruthTint{0.0f, 1.0f, 0.0f}, kPredictionTint{1.0f, 0.0f, 0.0f};

// Everything the field part needs, loaded and checked before any render.
struct FieldInputs {
  std::unique_ptr<refer::FieldPredictor> predictor;
  masks::QuerySet query_set;  // the trained queries, then the unseen ones
  std::vector<QueryInfo> queries;
  std::vector<UnseenQuery> unseen;      // unseen_queries.h: scored apart
  std::vector<QueryInfo> unseen_infos;  // theirs, in the same order
  std::optional<GroundTruth> truth;
  masks::WorkspaceImages images;
  std::vector<refer::QueryView> views;
  // (query, view) -> ground truth warped into the undistorted frame; absent: none given.
  std::map<std::pair<std::string, std::string>, masks::MaskImage> truth_masks;
  std::vector<pairs::PairRow> pairs;  // the view pairs of the cross-view analysis
  std::vector<refer::QueryView> pair_views;  // their cameras (no photos)
};

std::vector<pairs::PairRow> ChoosePairs(const fs::path& pairs_file, const std::vector<refer::QueryView>& views,
                                        int max_pairs, std::string* source) {
  if (!fs::is_regular_file(pairs_file) || max_pairs <= 0) return {};
  std::ifstream in(pairs_file);
  std::vector<pairs::PairRow> rows = pairs::ReadPairsTsv(in, pairs_file.string());
  std::set<std::string> evaluated;
  for (const refer::QueryView& v : views) evaluated.insert(v.name);
  std::vector<pairs::PairRow> inside;
  for (const pairs::PairRow& r : rows) {
    if (evaluated.count(r.view_a) && evaluated.count(r.view_b)) inside.push_back(r);
  }
  *source = inside.empty() ? "all pairs of pairs.tsv" : "pairs of evaluated views";
  if (!inside.empty()) rows = inside;
  std::stable_sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.overlap > b.overlap; });
  if (rows.size() > static_cast<size_t>(max_pairs)) rows.resize(static_cast<size_t>(max_pairs));
  return rows;
}

FieldInputs LoadFieldInputs(Workspace& ws, const EvalOptions& o, json* summary, std::vector<std::string>* warnings) {
  FieldInputs in;
  in.predictor = refer::FieldPredictor::Load(ws, o.text_model_dir);
  in.predictor->SetUnseenText(refer::ParseUnseenText(o.unseen_text));
  std::vector<masks::Query> qs;
  for (const json& q : in.predictor->field().info.value("queries", json::array())) {
    masks::Query query{q.value("id", ""), q.value("text", ""), std::nullopt};
    if (q.contains("object") && q["object"].is_string()) query.object = q["object"].get<std::string>();
    qs.push_back(query);
  }
  const size_t num_trained = qs.size();
  in.unseen = CollectUnseenQueries(in.predictor->field().info, o.queries_file, masks::QuerySet(qs));
  for (const UnseenQuery& u : in.unseen) qs.push_back(u.query);
  in.query_set = masks::QuerySet(qs);
  in.truth.emplace(GroundTruth::Open(o.ground_truth, in.query_set));
  for (const std::string& w : in.truth->warnings()) warnings->push_back(w);
  const std::map<std::string, LanguageLevel> levels = ReadLevels(o.ground_truth);
  for (size_t k = 0; k < qs.size(); ++k) {
    const masks::Query& q = qs[k];
    const auto it = levels.find(q.id);
    (k < num_trained ? in.queries : in.unseen_infos)
        .push_back({q.id, q.text, q.object.value_or(q.id), it != levels.end() ? it->second : LevelFromText(q.text)});
  }
  (*summary)["levels_from"] = levels.empty() ? "text rule" : "ground truth metadata";
  in.images = masks::WorkspaceImages::Load(ws.root());
  in.views = refer::LoadWorkspaceViews(ws, {}, o.views);

  // A ground-truth test list that disagrees with the split the field honoured is a protocol breach.
  const json split = in.predictor->field().info.value("split", json::object());
  std::set<std::string> trained_test;
  for (const json& v : split.value("test_views", json::array())) trained_test.insert(v.get<std::string>());
  std::vector<std::string> trained_on;
  for (const std::string& v : in.truth->test_views()) {
    const masks::WorkspaceImage* wi = in.images.Find(v);
    if (wi && !trained_test.count(wi->name)) trained_on.push_back(wi->name);
  }
  if (!trained_on.empty()) {
    warnings->push_back(fmt::format("{} of the ground truth's test views ({}, ...) were training views of the field; "
                                    "train with --test-views {} for a clean split",
                                    trained_on.size(), trained_on.front(), (o.ground_truth / "test_views.txt").string()));
  }
  // Ground truth of the evaluated views, decoded and size-checked now.
  for (const refer::QueryView& v : in.views) {
    for (const std::vector<QueryInfo>* list : {&in.queries, &in.unseen_infos}) {
      for (const QueryInfo& q : *list) {
        std::optional<masks::MaskImage> m = WarpedTruth(*in.truth, in.images, q.id, v.name);
        if (m) in.truth_masks.emplace(std::make_pair(q.id, v.name), std::move(*m));
      }
    }
  }
  std::string pair_source;
  in.pairs = ChoosePairs(ws.Path(layout::kPairsTsv), in.views, o.max_pairs, &pair_source);
  (*summary)["pairs_from"] = pair_source;
  std::set<std::string> pair_names;
  for (const pairs::PairRow& p : in.pairs) {
    pair_names.insert(p.view_a);
    pair_names.insert(p.view_b);
  }
  if (!pair_names.empty()) {
    // Cameras only: loading their photos would be wasted.
    std::vector<refer::QueryView> all = refer::LoadWorkspaceViews(ws, {pair_names.begin(), pair_names.end()}, refer::ViewChoice::kAll);
    for (refer::QueryView& v : all) v.rgb.clear();
    in.pair_views = std::move(all);
  }
  return in;
}

struct FieldScores {
  std::vector<ViewScore> rows, pseudo_rows;
  std::vector<ViewScore> unseen_rows;  // the unseen phrasings' (no pictures, pairs or pseudo masks)
  std::vector<PairScore> pairs;
  std::vector<ReportView> report_views;
  size_t skipped_no_truth = 0, skipped_empty_truth = 0;
  double false_positive_area = 0;  // summed, / skipped_empty_truth
  size_t queries_without_truth = 0;
};

// The pseudo masks of the training views against the same ground truth.
void ScorePseudoMasks(Workspace& ws, const FieldInputs& in, FieldScores* s) {
  if (!fs::is_regular_file(ws.Path(layout::kMasksManifest))) return;
  const json manifest = ReadJsonFile(ws.Path(layout::kMasksManifest));
  std::set<std::string> trained;  // a held-out query's masks were not the field's labels
  for (const QueryInfo& q : in.queries) trained.insert(q.id);
  std::set<std::string> test;
  for (const json& v : in.predictor->field().info.value("split", json::object()).value("test_views", json::array())) {
    test.insert(v.get<std::string>());
  }
  for (const json& m : manifest.value("masks", json::array())) {
    const std::string q = m.value("query", ""), image = m.value("image", "");
    if (test.count(image) || !trained.count(q) || m.value("file", "").empty()) continue;
    const std::optional<masks::MaskImage> truth = WarpedTruth(*in.truth, in.images, q, image);
    if (!truth || masks::MaskArea(*truth) == 0) continue;
    const masks::MaskImage pseudo = masks::ReadMaskFile(ws.Path(layout::kMasksDir) / m.value("file", "")).mask;
    s->pseudo_rows.push_back({q, image, CountMasks(pseudo, *truth)});
  }
}

void ScoreField(const FieldInputs& in, const EvalOptions& o, const fs::path& out, FieldScores* s) {
  refer::FieldPredictor& p = *in.predictor;
  // Evaluated cameras first, then the pairs' cameras: one logits pass per query serves both.
  std::vector<splat::RasterCamera> cameras;
  for (const refer::QueryView& v : in.views) cameras.push_back(v.camera);
  for (const refer::QueryView& v : in.pair_views) cameras.push_back(v.camera);
  const size_t pair0 = in.views.size();
  std::map<std::string, size_t> pair_index;
  for (size_t i = 0; i < in.pair_views.size(); ++i) pair_index[in.pair_views[i].name] = i;
  std::set<std::string> photos_written;
  ProgressBar bar("eval", static_cast<int64_t>(in.queries.size()));
  for (const QueryInfo& q : in.queries) {
    bar.SetStatus(q.id);
    if (!in.truth->HasQuery(q.id)) {
      ++s->queries_without_truth;
      bar.Advance();
      continue;
    }
    // The evaluated and pair cameras in one pass.
    const std::vector<std::vector<float>> logits = p.Logits(q.text, cameras);
    for (size_t v = 0; v < in.views.size(); ++v) {
      const refer::QueryView& view = in.views[v];
      const auto truth = in.truth_masks.find({q.id, view.name});
      if (truth == in.truth_masks.end()) {
        ++s->skipped_no_truth;
        continue;
      }
      const refer::LogitImage image = p.Render(logits[v], view.camera);
      const masks::MaskImage mask = image.Mask();
      if (masks::MaskArea(truth->second) == 0) {
        ++s->skipped_empty_truth;
        s->false_positive_area += masks::MaskAreaFraction(mask);
        continue;
      }
      const MaskCounts counts = CountMasks(mask, truth->second);
      s->rows.push_back({q.id, view.name, counts});
      ReportView rv{q.id, view.name, counts.IoU(), counts.Precision(), counts.Recall(), "", "", "", ""};
      const std::string stem = masks::ImageStem(view.name);
      rv.photo = "report_files/photos/" + stem + ".png";
      if (photos_written.insert(view.name).second) {
        WritePngAtomic(out / rv.photo, refer::PhotoMat(view.rgb, mask.width, mask.height));
      }
      rv.truth = "report_files/" + q.id + "/" + stem + "_truth.png";
      rv.predicted = "report_files/" + q.id + "/" + stem + "_mask.png";
      rv.heat = "report_files/" + q.id + "/" + stem + "_heat.png";
      WritePngAtomic(out / rv.truth, refer::Overlay(view.rgb, truth->second, kTruthTint));
      WritePngAtomic(out / rv.predicted, refer::Overlay(view.rgb, mask, kPredictionTint));
      WritePngAtomic(out / rv.heat, refer::HeatMap(image));
      s->report_views.push_back(rv);
    }
    if (!in.pairs.empty()) {
      std::vector<refer::FieldPredictor::Responses> responses;
      for (size_t v = 0; v < in.pair_views.size(); ++v) {
        responses.push_back(p.RenderedResponses(logits[pair0 + v], cameras[pair0 + v]));
      }
      for (const pairs::PairRow& pr : in.pairs) {
        const auto& ra = responses[pair_index.at(pr.view_a)];
        const auto& rb = responses[pair_index.at(pr.view_b)];
        const std::vector<uint32_t> visible = JointlyVisible(ra.weight, rb.weight);
        s->pairs.push_back({q.id, pr.view_a, pr.view_b, ScoreCrossView(ra.response, rb.response, visible, o.top_k)});
      }
    }
    bar.Advance();
  }
  bar.Finish();
}

// The unseen phrasings through the predictor as any text, on the evaluated views.
void ScoreUnseen(const FieldInputs& in, FieldScores* s) {
  if (in.unseen_infos.empty()) return;
  refer::FieldPredictor& p = *in.predictor;
  std::vector<splat::RasterCamera> cameras;
  for (const refer::QueryView& v : in.views) cameras.push_back(v.camera);
  ProgressBar bar("eval unseen", static_cast<int64_t>(in.unseen_infos.size()));
  for (const QueryInfo& q : in.unseen_infos) {
    bar.SetStatus(q.id);
    if (in.truth->HasQuery(q.id)) {
      const std::vector<std::vector<float>> logits = p.Logits(q.text, cameras);
      for (size_t v = 0; v < in.views.size(); ++v) {
        const auto truth = in.truth_masks.find({q.id, in.views[v].name});
        if (truth == in.truth_masks.end() || masks::MaskArea(truth->second) == 0) continue;
        const masks::MaskImage mask = p.Render(logits[v], in.views[v].camera).Mask();
        s->unseen_rows.push_back({q.id, in.views[v].name, CountMasks(mask, truth->second)});
      }
    }
    bar.Advance();
  }
  bar.Finish();
}

// Where the ground truth has the scene's geometry and true cameras: every
// query's 3D selection against the Gaussians of its object (selection_3d.h).
struct Selection3d {
  GaussianOwners owners;
  std::vector<std::pair<const QueryInfo*, SelectionScore>> rows, unseen_rows;  // trained queries; unseen phrasings
};

std::optional<Selection3d> ScoreSelections(Workspace& ws, const FieldInputs& in, const EvalOptions& o,
                                           const std::optional<PoseAlignment>& poses, std::vector<std::string>* warnings) {
  const fs::path scene = o.ground_truth / "scene.json";
  if (!fs::is_regular_file(scene)) return std::nullopt;
  std::optional<PoseAlignment> alignment = poses;
  if (!alignment) {
    const fs::path truth_cameras = o.ground_truth / "sparse";
    if (!fs::is_directory(truth_cameras) || !fs::is_directory(ws.Path(layout::kSparseModel))) {
      warnings->push_back(fmt::format("{} has the scene's geometry but no true cameras ({}/ or --reference-poses): "
                                      "no 3D selection scores", scene.string(), truth_cameras.string()));
      return std::nullopt;
    }
    alignment = AlignPoses(ReadModelPoses(ws.Path(layout::kSparseModel)), ReadModelPoses(truth_cameras), o.pose);
  }
  const std::vector<synth::SceneShape> shapes = synth::ReadSceneShapes(scene);
  refer::FieldPredictor& p = *in.predictor;
  Selection3d out;
  out.owners = LabelGaussians(p.gaussians(), shapes, *alignment, o.margin_3d);
  const std::vector<std::string>& objects = out.owners.objects;
  // Every scored query's and unseen phrasing's selection in one batch
  // (FieldPredictor::Selections shares each training view's renders).
  std::vector<std::pair<const QueryInfo*, int>> scored;  // (query, its object); unseen phrasings from `trained` on
  for (const QueryInfo& q : in.queries) {
    const auto it = std::find(objects.begin(), objects.end(), q.object);
    if (it != objects.end()) scored.emplace_back(&q, static_cast<int>(it - objects.begin()));
  }
  const size_t trained = scored.size();
  for (const QueryInfo& q : in.unseen_infos) {  // answered as any text (--unseen-text)
    const auto it = std::find(objects.begin(), objects.end(), q.object);
    if (it != objects.end()) scored.emplace_back(&q, static_cast<int>(it - objects.begin()));
  }
  std::vector<std::string> texts;
  for (const auto& [q, object] : scored) texts.push_back(q->text);
  const std::vector<std::vector<uint32_t>> selections = p.Selections(texts);
  for (size_t k = 0; k < scored.size(); ++k) {
    auto& rows = k < trained ? out.rows : out.unseen_rows;
    rows.emplace_back(scored[k].first, ScoreSelection(selections[k], out.owners, scored[k].second));
  }
  return out;
}

// Means of precision, recall and IoU over a list of scored selections.
json SelectionMeans(const std::vector<std::pair<const QueryInfo*, SelectionScore>>& rows) {
  double precision = 0, recall = 0, iou = 0;
  for (const auto& [q, score] : rows) {
    precision += score.precision();
    recall += score.recall();
    iou += score.iou();
  }
  const double n = rows.empty() ? 1.0 : static_cast<double>(rows.size());
  return {{"queries", rows.size()}, {"precision", precision / n}, {"recall", recall / n}, {"iou", iou / n}};
}

json Selection3dJson(const Selection3d& sel) {
  const GaussianOwners& owners = sel.owners;
  json objects = json::object();
  for (size_t k = 0; k < owners.objects.size(); ++k) objects[owners.objects[k]] = owners.counts[k];
  json j = {{"margin", owners.margin},
            {"rule", "centre within margin of the object's solid, cameras aligned by Sim(3)"},
            {"object_gaussians", objects},
            {"background_gaussians", std::count(owners.owner.begin(), owners.owner.end(), -1)}};
  j.update(SelectionMeans(sel.rows));
  return j;
}

std::string Selection3dCsv(const Selection3d& sel) {
  std::string csv = "query,object,selected,object_gaussians,hits,precision,recall,iou\n";
  for (const auto* rows : {&sel.rows, &sel.unseen_rows}) {  // the trained queries, then the unseen phrasings
    for (const auto& [q, s] : *rows) {
      csv += fmt::format("{},{},{},{},{},{:.6f},{:.6f},{:.6f}\n", q->id, CsvField(q->object), s.selected, s.object,
                         s.hits, s.precision(), s.recall(), s.iou());
    }
  }
  return csv;
}

json LevelsJson(const std::map<LanguageLevel, double>& m) {
  json j = json::object();
  for (const auto& [level, v] : m) j[LanguageLevelName(level)] = v;
  return j;
}

std::string PerViewCsv(const FieldScores& s, const FieldInputs& in) {
  std::map<std::string, std::string> object_of;
  for (const QueryInfo& q : in.queries) object_of[q.id] = q.object;
  std::string csv = "query,object,view,iou,precision,recall,predicted_fraction,truth_fraction\n";
  for (const ViewScore& r : s.rows) {
    const double px = static_cast<double>(r.counts.pixels);
    csv += fmt::format("{},{},{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f}\n", r.query, object_of[r.query], r.view, r.counts.IoU(),
                       r.counts.Precision(), r.counts.Recall(), r.counts.predicted / px, r.counts.truth / px);
  }
  return csv;
}

std::string PerQueryCsv(const std::vector<QueryInfo>& queries, const std::map<std::string, QueryAggregate>& field,
                        const std::map<std::string, QueryAggregate>& pseudo, const std::map<std::string, PairAggregate>& pairs) {
  std::string csv = "query,text,object,level,views,miou,precision,recall,pseudo_miou,pseudo_views,gv_iou,pearson,pairs\n";
  for (const QueryInfo& q : queries) {
    const auto f = field.find(q.id);
    const auto p = pseudo.find(q.id);
    const auto c = pairs.find(q.id);
    auto num = [](bool has, double v) { return has ? fmt::format("{:.6f}", v) : std::string(); };
    csv += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{}\n", q.id, CsvField(q.text), CsvField(q.object), LanguageLevelName(q.level),
                       f != field.end() ? f->second.views : 0, num(f != field.end(), f != field.end() ? f->second.miou : 0),
                       num(f != field.end(), f != field.end() ? f->second.precision : 0),
                       num(f != field.end(), f != field.end() ? f->second.recall : 0),
                       num(p != pseudo.end(), p != pseudo.end() ? p->second.miou : 0), p != pseudo.end() ? p->second.views : 0,
                       num(c != pairs.end(), c != pairs.end() ? c->second.gv_iou : 0),
                       num(c != pairs.end(), c != pairs.end() ? c->second.pearson : 0), c != pairs.end() ? c->second.pairs : 0);
  }
  return csv;
}

// Every file below `dir`, by relative name, size and content.
std::string TreeFingerprint(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files.push_back(e.path().lexically_relative(dir));
  }
  std::sort(files.begin(), files.end());
  return FingerprintFiles(dir, files);
}

// What the recorded evaluation depends on: the field, the ground truth, the reference poses, the model.
json EvalInputs(const Workspace& ws, const EvalOptions& o) {
  json inputs = json::object();
  if (!o.ground_truth.empty()) {
    inputs["field"] = FingerprintFile(ws.Path(layout::kFieldTensors));
    inputs["gaussians"] = FingerprintFile(ws.Path(layout::kGaussiansPly));
    inputs["ground_truth"] = TreeFingerprint(o.ground_truth);
  }
  if (!o.queries_file.empty() && fs::is_regular_file(o.queries_file)) inputs["queries"] = FingerprintFile(o.queries_file);
  if (!o.reference_poses.empty()) {
    inputs["reference_poses"] = TreeFingerprint(o.reference_poses);
    inputs["model"] = TreeFingerprint(ws.Path(layout::kSparseModel));
  }
  return inputs;
}

json EvalFlags(const EvalOptions& o) {
  auto path = [](const fs::path& p) { return p.empty() ? std::string() : fs::absolute(p).lexically_normal().string(); };
  json flags = {{"ground_truth", path(o.ground_truth)}, {"reference_poses", path(o.reference_poses)},
          {"views", refer::ViewChoiceName(o.views)}, {"top_k", o.top_k}, {"max_pairs", o.max_pairs},
          {"robust", o.pose.loss == RobustLoss::kHuber ? "huber" : "cauchy"}, {"margin_3d", o.margin_3d}};
  if (!o.queries_file.empty()) flags["queries"] = path(o.queries_file);  // absent: older records match
  if (o.unseen_text != "object") flags["unseen_text"] = o.unseen_text;
  return flags;
}

json PosesJson(const PoseAlignment& a) {
  return {{"reference_images", a.reference_images},
          {"estimated_images", a.estimated_images},
          {"registered", a.images.size()},
          {"registered_fraction", a.registered_fraction()},
          {"scale", a.scale},
          {"extent", a.extent},
          {"median_rotation_deg", a.median_rotation_deg},
          {"median_position", a.median_position},
          {"median_position_rel", a.median_position_rel},
          {"unregistered", a.unregistered}};
}

std::string PosesCsv(const PoseAlignment& a) {
  std::string csv = "image,rotation_error_deg,position_error,position_error_rel\n";
  for (const ImagePoseError& e : a.images) {
    csv += fmt::format("{},{:.6f},{:.6g},{:.6f}\n", CsvField(e.name), e.rotation_deg, e.position, e.position_rel);
  }
  return csv;
}

// The evaluation in an opened workspace: decide (the eval stage, when it
// writes into the workspace), score, write the report, commit or replace --out.
EvalResult EvalInWorkspace(Workspace& ws, const EvalOptions& o, StageRun& run) {
  const bool default_out = o.out_dir.empty();
  EvalResult result;
  result.out_dir = default_out ? ws.Path(layout::kEvalDir) : o.out_dir;
  json summary = {{"format", "carf-eval"}, {"version", 1}, {"workspace", fs::absolute(ws.root()).string()},
                  {"scene", fs::absolute(ws.root()).filename().string()}, {"views", refer::ViewChoiceName(o.views)},
                  {"threshold", "logit >= 0"}};

  // 1. Up to date? Decided from fingerprints alone (cheap: the pipeline's plan asks this).
  if (!o.ground_truth.empty() && !fs::is_regular_file(ws.Path(layout::kFieldConfig))) {
    ThrowInput("{} has no trained field (field/config.json); run carf_train first", ws.root().string());
  }
  if (!o.ground_truth.empty() && !fs::is_directory(o.ground_truth)) ThrowInput("--ground-truth {}: not a folder", o.ground_truth.string());
  if (!o.reference_poses.empty() && !fs::is_directory(ws.Path(layout::kSparseModel))) {
    ThrowInput("{} has no sparse model (colmap/sparse/0); run carf_sfm first", ws.root().string());
  }
  if (!o.reference_poses.empty() && !fs::is_directory(o.reference_poses)) ThrowInput("--reference-poses {}: not a folder", o.reference_poses.string());
  const json inputs = EvalInputs(ws, o), flags = EvalFlags(o);
  if (!default_out) ReportStageCheck(o.check, "eval", o.force, "--out is not recorded in the workspace");
  if (default_out && run.UpToDate(inputs, flags, ws.Path(layout::kEvalSummary), o.force, o.check)) {
    log::Info("eval: up to date (same field, ground truth and flags); use --force to rerun");
    result.summary = ReadJsonFile(ws.Path(layout::kEvalSummary));
    return result;
  }

  // 2. Inputs, all checked before anything is written.
  std::optional<PoseAlignment> poses;
  if (!o.reference_poses.empty()) {
    poses = AlignPoses(ReadModelPoses(ws.Path(layout::kSparseModel)), ReadModelPoses(o.reference_poses), o.pose);
  }
  std::optional<FieldInputs> field;
  if (!o.ground_truth.empty()) {
    field.emplace(LoadFieldInputs(ws, o, &summary, &result.warnings));
    summary["ground_truth"] = {{"dir", fs::absolute(o.ground_truth).string()}, {"layout", TruthLayoutName(field->truth->layout())}};
  }
  for (const std::string& w : result.warnings) log::Warn("{}", w);

  // 3. Scores and pictures, into a staging folder.
  // The guard removes what is left of the staged folder (nothing once it is swapped in).
  std::optional<Workspace::Staging> beside_out;
  const Workspace::Staging& staging = default_out ? run.Staging() : beside_out.emplace(TempSiblingPath(o.out_dir));
  const fs::path out = default_out ? staging.Path(layout::kEvalDir) : staging.dir();
  fs::create_directories(out);
  ReportInput report;
  report.title = "CaRF evaluation: " + summary["scene"].get<std::string>();
  if (field) {
    FieldScores s;
    ScorePseudoMasks(ws, *field, &s);
    ScoreField(*field, o, out, &s);
    ScoreUnseen(*field, &s);
    const auto per_query = AggregateByQuery(s.rows), pseudo = AggregateByQuery(s.pseudo_rows);
    const auto pair_agg = AggregatePairs(s.pairs);
    double gv = 0, rho = 0;
    for (const PairScore& p : s.pairs) {
      gv += p.score.gv_iou;
      rho += p.score.pearson;
    }
    summary["field"] = {{"miou_queries", MeanOverQueries(per_query)},
                        {"miou_objects", MeanOverObjects(per_query, field->queries)},
                        {"miou_by_level", LevelsJson(MeanByLevel(per_query, field->queries))},
                        {"queries_scored", per_query.size()},
                        {"queries_without_truth", s.queries_without_truth},
                        {"scored", s.rows.size()},
                        {"skipped_no_truth", s.skipped_no_truth},
                        {"skipped_empty_truth", s.skipped_empty_truth},
                        {"false_positive_area", s.skipped_empty_truth ? s.false_positive_area / static_cast<double>(s.skipped_empty_truth) : 0.0}};
    summary["pseudo_masks"] = {{"miou_queries", MeanOverQueries(pseudo)},
                               {"miou_objects", MeanOverObjects(pseudo, field->queries)},
                               {"scored", s.pseudo_rows.size()}};
    summary["cross_view"] = {{"top_k", o.top_k},
                             {"pairs", field->pairs.size()},
                             {"gv_iou", s.pairs.empty() ? json() : json(gv / static_cast<double>(s.pairs.size()))},
                             {"pearson", s.pairs.empty() ? json() : json(rho / static_cast<double>(s.pairs.size()))}};
    summary["model"] = field->predictor->field().info.value("training", json::object());
    if (!field->unseen.empty()) {
      const auto unseen = AggregateByQuery(s.unseen_rows);
      summary["unseen"] = UnseenJson(field->unseen, field->unseen_infos, unseen);
      summary["unseen"]["answered_by"] = refer::UnseenTextName(field->predictor->unseen_text());
      WriteFileAtomic(out / "unseen.csv", UnseenCsv(field->unseen, field->unseen_infos, unseen));
    }
    WriteFileAtomic(out / "per_view.csv", PerViewCsv(s, *field));
    WriteFileAtomic(out / "per_query.csv", PerQueryCsv(field->queries, per_query, pseudo, pair_agg));
    report.queries = field->queries;
    report.field = per_query;
    report.pseudo = pseudo;
    report.pairs = pair_agg;
    report.views = std::move(s.report_views);
    if (fs::is_regular_file(ws.Path(layout::kFieldLog))) report.curves = ReadTrainingCurves(ReadFile(ws.Path(layout::kFieldLog)));
    const size_t warned = result.warnings.size();
    if (const std::optional<Selection3d> sel = ScoreSelections(ws, *field, o, poses, &result.warnings)) {
      summary["selection_3d"] = Selection3dJson(*sel);
      if (summary.contains("unseen")) summary["unseen"]["selection_3d"] = SelectionMeans(sel->unseen_rows);
      WriteFileAtomic(out / "selection_3d.csv", Selection3dCsv(*sel));
    }
    for (size_t w = warned; w < result.warnings.size(); ++w) log::Warn("{}", result.warnings[w]);
  }
  if (poses) {
    summary["poses"] = PosesJson(*poses);
    WriteFileAtomic(out / "poses.csv", PosesCsv(*poses));
    report.poses = &*poses;
  }
  summary["warnings"] = result.warnings;
  summary["seconds"] = run.Seconds();
  report.summary = summary;
  WriteFileAtomic(out / "summary.json", summary.dump(2) + "\n");
  WriteFileAtomic(out / "report.html", RenderReportHtml(report));

  // 4. Swap the whole folder in.
  if (default_out) {
    json results = json::object();
    if (summary.contains("field")) results["miou_queries"] = summary["field"]["miou_queries"];
    if (summary.contains("poses")) results["median_rotation_deg"] = summary["poses"]["median_rotation_deg"];
    run.Commit({layout::kEvalDir}, flags, inputs, results);
  } else {
    ReplaceDirectory(out, o.out_dir);
  }
  result.summary = summary;
  return result;
}

}  // namespace

EvalResult RunEval(const EvalOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  if (o.ground_truth.empty() && o.reference_poses.empty()) ThrowInput("give --ground-truth DIR, --reference-poses DIR or both");
  if (!(o.top_k > 0 && o.top_k <= 1)) ThrowInput("--top-k must be in (0, 1], got {}", o.top_k);
  if (!(o.margin_3d >= 0) || !std::isfinite(o.margin_3d)) ThrowInput("--margin-3d must be >= 0, got {}", o.margin_3d);
  const bool default_out = o.out_dir.empty();
  Workspace ws = Workspace::Open(o.workspace, default_out && !o.check ? Workspace::Mode::kExisting : Workspace::Mode::kReadOnly);
  StageRun run(ws, "eval", start);
  if (!default_out) return EvalInWorkspace(ws, o, run);  // --out: nothing recorded in the workspace
  return RecordingFailure(ws, "eval", [&] { return EvalInWorkspace(ws, o, run); });
}

}  // namespace carf::eval
