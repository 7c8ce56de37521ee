#include "carf/refer/query.h"

#include <algorithm>
#include <fstream>

#include <fmt/format.h>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/image_write.h"
#include "carf/core/log.h"
#include "carf/core/progress.h"
#include "carf/core/stage.h"
#include "carf/core/test_split.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/fitting/training_views.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/query_images.h"
#include "carf/refer/query_views.h"
#include "carf/splat/ply_io.h"
#include "carf/splat/rasterizer.h"

namespace carf::refer {

namespace {

using nlohmann::json;

struct Text {
  std::string id, text;
};

// The texts to render with their ids: the given ones (a trained query's id
// when the text is one, else t000, t001, ...), then with all_queries every
// trained query.
std::vector<Text> QueryTexts(const QueryOptions& o, const FieldPredictor& predictor) {
  std::vector<Text> texts;
  int untrained = 0;
  for (const std::string& text : o.texts) {
    std::string id = predictor.TrainedId(text);
    if (id.empty()) id = fmt::format("t{:03d}", untrained++);
    texts.push_back({id, text});
  }
  if (o.all_queries) {
    for (const json& q : predictor.field().info.value("queries", json::array())) {
      texts.push_back({q.value("id", ""), q.value("text", "")});
    }
  }
  return texts;
}

// What the render stage's output depends on, and its flags.
json RenderInputs(const Workspace& ws) {
  return {{"field", FingerprintFile(ws.Path(layout::kFieldTensors))},
          {"gaussians", FingerprintFile(ws.Path(layout::kGaussiansPly))}};
}

json RenderFlags(const QueryOptions& o) {
  return {{"texts", o.texts}, {"views", o.views}, {"split", o.train_views ? "train" : "test"},
          {"camera", o.camera_file.empty() ? std::string() : fs::absolute(o.camera_file).lexically_normal().string()},
          {"images", o.write_images}};
}

// The queries in an opened workspace; `run` set when they are the render
// stage (--all-queries into the workspace), which decides, stages and commits.
QueryResult QueryInWorkspace(Workspace& ws, const QueryOptions& o, StageRun* run) {
  const bool stage = run != nullptr;
  QueryResult result;
  json inputs, flags;
  if (stage) {
    if (!fs::is_regular_file(ws.Path(layout::kFieldTensors))) {
      ThrowInput("{} has no trained field (field/field.safetensors); run carf_train first", ws.root().string());
    }
    inputs = RenderInputs(ws);
    flags = RenderFlags(o);
    if (run->UpToDate(inputs, flags, ws.Path(layout::kRendersIndex), o.force, o.check)) {
      log::Info("render: up to date (same field and flags); use --force to rerun");
      result.out_dir = ws.Path(layout::kRendersDir);
      result.up_to_date = true;
      return result;
    }
  }
  const std::unique_ptr<FieldPredictor> predictor = FieldPredictor::Load(ws, o.text_model_dir);
  predictor->SetUnseenText(ParseUnseenText(o.unseen_text));
  const std::vector<QueryView> views = o.camera_file.empty() ? LoadWorkspaceViews(ws, o.views, o.train_views ? ViewChoice::kTrain : ViewChoice::kTest) : LoadCameraFileViews(o.camera_file);
  std::vector<splat::RasterCamera> cameras;
  for (const QueryView& v : views) cameras.push_back(v.camera);
  // The render stage writes into a staging folder swapped in at the end.
  const fs::path out = stage ? run->Staged(layout::kRendersDir) : (o.out_dir.empty() ? ws.Path("query") : o.out_dir);
  result.out_dir = stage ? ws.Path(layout::kRendersDir) : out;
  const std::vector<Text> texts = QueryTexts(o, *predictor);
  result.views = views.size();
  ProgressBar bar("render", static_cast<int64_t>(texts.size()));
  for (const auto& [id, text] : texts) {
    const std::vector<std::vector<float>> logits = predictor->Logits(text, cameras);
    for (size_t v = 0; v < views.size(); ++v) {
      const QueryView& view = views[v];
      const LogitImage image = predictor->Render(logits[v], view.camera);
      const masks::MaskImage mask = image.Mask();
      QueryViewResult row;
      row.query_id = id;
      row.text = text;
      row.view = view.name;
      row.area_fraction = masks::MaskAreaFraction(mask);
      row.max_logit = image.logit.empty() ? 0.0 : *std::max_element(image.logit.begin(), image.logit.end());
      if (o.write_images) {
        const fs::path stem = out / id / fs::path(view.name).replace_extension().string();
        WritePngAtomic(fs::path(stem.string() + "_mask.png"), MaskToMat(mask));
        WritePngAtomic(fs::path(stem.string() + "_heat.png"), HeatMap(image));
        WritePngAtomic(fs::path(stem.string() + "_overlay.png"), Overlay(view.rgb, mask, {1.0f, 0.0f, 0.0f}));
      }
      if (o.keep_masks) row.mask = mask;
      result.rows.push_back(std::move(row));
    }
    if (!o.export_ply.empty()) {
      fs::path path = o.export_ply;
      if (o.texts.size() > 1) path = path.parent_path() / (path.stem().string() + "_" + id + path.extension().string());
      if (!path.parent_path().empty()) fs::create_directories(path.parent_path());
      const splat::GaussianSet subset = GaussianSubset(predictor->gaussians(), predictor->Selection(text));
      splat::WriteGaussiansPly(subset, path);
      result.exported.emplace_back(path, subset.size());
    }
    bar.Advance();
  }
  bar.Finish();
  if (o.all_queries) {
    std::string csv = "query,view,area_fraction,max_logit,text\n";
    for (const QueryViewResult& r : result.rows) {
      csv += fmt::format("{},{},{:.6f},{:.4f},{}\n", CsvField(r.query_id), CsvField(r.view), r.area_fraction, r.max_logit,
                         CsvField(r.text));
    }
    fs::create_directories(out);
    WriteFileAtomic(out / "index.csv", csv);
  }
  if (stage) run->Commit({layout::kRendersDir}, flags, inputs, {{"renders", result.rows.size()}});
  return result;
}

}  // namespace

QueryResult RunQuery(const QueryOptions& o) {
  if (o.texts.empty() && !o.all_queries) ThrowInput("give at least one --text, or --all-queries");
  const bool stage = o.all_queries && o.out_dir.empty();
  if (o.check && !stage) ThrowInput("--check asks about the render stage: give --all-queries without --out");
  Workspace ws = Workspace::Open(o.workspace, stage && !o.check ? Workspace::Mode::kExisting : Workspace::Mode::kReadOnly);
  if (!stage) return QueryInWorkspace(ws, o, nullptr);
  StageRun run(ws, "render");
  return RecordingFailure(ws, "render", [&] { return QueryInWorkspace(ws, o, &run); });
}

}  // namespace carf::refer
