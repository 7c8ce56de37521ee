#include "carf/refer/query.h"

#include <algorithm>
#include <fstream>

#include <fmt/format.h>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/log.h"
#include "carf/core/test_split.h"
#include "carf/core/workspace.h"
#include "carf/recon/training_views.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/query_images.h"
#include "carf/refer/query_views.h"
#include "carf/splat/ply_io.h"
#include "carf/splat/rasterizer.h"

namespace carf::refer {

QueryResult RunQuery(const QueryOptions& o) {
  if (o.texts.empty()) ThrowInput("give at least one --text");
  Workspace ws = Workspace::Open(o.workspace, Workspace::Mode::kReadOnly);
  const std::unique_ptr<FieldPredictor> predictor = FieldPredictor::Load(ws, o.text_model_dir);
  const std::vector<QueryView> views = o.camera_file.empty() ? LoadWorkspaceViews(ws, o.views, o.train_views ? ViewChoice::kTrain : ViewChoice::kTest) : LoadCameraFileViews(o.camera_file);
  std::vector<splat::RasterCamera> cameras;
  for (const QueryView& v : views) cameras.push_back(v.camera);
  QueryResult result;
  result.out_dir = o.out_dir.empty() ? ws.Path("query") : o.out_dir;
  int untrained = 0;
  for (const std::string& text : o.texts) {
    std::string id = predictor->TrainedId(text);
    if (id.empty()) id = fmt::format("t{:03d}", untrained++);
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
        const fs::path stem = result.out_dir / id / fs::path(view.name).replace_extension().string();
        WritePngFile(fs::path(stem.string() + "_mask.png"), MaskToMat(mask));
        WritePngFile(fs::path(stem.string() + "_heat.png"), HeatMap(image));
        WritePngFile(fs::path(stem.string() + "_overlay.png"), Overlay(view.rgb, mask, {1.0f, 0.0f, 0.0f}));
      }
      if (o.keep_masks) row.mask = mask;
      result.rows.push_back(std::move(row));
    }
    if (!o.export_ply.empty()) {
      fs::path path = o.export_ply;
      if (o.texts.size() > 1) path = path.parent_path() / (path.stem().string() + "_" + id + path.extension().string());
      if (!path.parent_path().empty()) fs::create_directories(path.parent_path());
      const splat::GaussianSet subset = SelectedGaussians(predictor->gaussians(), predictor->MeanCameraLogits(text));
      splat::WriteGaussiansPly(subset, path);
      result.exported.emplace_back(path, subset.size());
    }
  }
  return result;
}

}  // namespace carf::refer
