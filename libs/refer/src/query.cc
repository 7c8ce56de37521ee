#include "carf/refer/query.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/log.h"
#include "carf/core/test_split.h"
#include "carf/core/workspace.h"
#include "carf/recon/training_views.h"
#include "carf/refer/field_io.h"
#include "carf/refer/objective.h"
#include "carf/refer/training_data.h"
#include "carf/splat/ply_io.h"
#include "carf/splat/rasterizer.h"
#include "carf/text/model_location.h"
#include "carf/text/text_encoder.h"

namespace carf::refer {

namespace {

struct QueryView {
  std::string name;
  splat::RasterCamera camera;
  std::vector<float> rgb;  // planar 3 x H x W in [0, 1], empty: no photo
};

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void WritePng(const fs::path& path, const cv::Mat& image) {
  std::vector<uchar> png;
  if (!cv::imencode(".png", image, png)) ThrowError("{}: PNG encoding failed", path.string());
  fs::create_directories(path.parent_path());
  WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

std::vector<QueryView> WorkspaceViews(Workspace& ws, const QueryOptions& o) {
  recon::ViewLoadOptions vo;
  vo.max_side = 0;
  vo.use_test_views = true;
  vo.test_views = ResolveTestSplit(ws, WorkspaceImageNames(ws), {}, false).test_views;
  const recon::ViewSet set = recon::ViewSet::Load(ws.Path("colmap/undistorted/images"),
                                                  ws.Path("colmap/undistorted/sparse"), vo);
  std::vector<size_t> chosen;
  if (!o.views.empty()) {
    for (const std::string& want : o.views) {
      bool found = false;
      for (size_t i = 0; i < set.views().size(); ++i) {
        const std::string& name = set.views()[i].name;
        if (name == want || fs::path(name).replace_extension().string() == want) {
          chosen.push_back(i);
          found = true;
        }
      }
      if (!found) ThrowInput("--views: '{}' is not an image of the workspace", want);
    }
  } else {
    chosen = o.train_views ? set.TrainIndices() : set.TestIndices();
    if (chosen.empty()) ThrowInput("the workspace has no {} views; name some with --views", o.train_views ? "training" : "test");
  }
  std::vector<QueryView> out;
  for (size_t i : chosen) {
    QueryView v;
    v.name = set.views()[i].name;
    v.camera = set.views()[i].camera;
    v.rgb = set.Image(i)->rgb;
    out.push_back(std::move(v));
  }
  return out;
}

std::vector<QueryView> FileViews(const fs::path& cameras_txt) {
  const fs::path images_txt = cameras_txt.parent_path() / "images.txt";
  std::ifstream cin(cameras_txt), iin(images_txt);
  if (!cin) ThrowInput("{}: cannot read", cameras_txt.string());
  if (!iin) ThrowInput("{}: cannot read (the images.txt beside --camera)", images_txt.string());
  const auto cameras = colmap::ReadCamerasText(cin);
  const auto images = colmap::ReadImagesText(iin);
  std::vector<QueryView> out;
  for (const auto& [id, image] : images) {
    const auto it = cameras.find(image.camera_id);
    if (it == cameras.end()) ThrowInput("{}: image {} names camera {} which is not in {}", images_txt.string(), image.name, image.camera_id, cameras_txt.string());
    QueryView v;
    v.name = image.name;
    v.camera = splat::RasterCameraFromColmap(it->second, image);
    out.push_back(std::move(v));
  }
  if (out.empty()) ThrowInput("{}: no image", images_txt.string());
  return out;
}

}  // namespace

QueryResult RunQuery(const QueryOptions& o) {
  if (o.texts.empty()) ThrowInput("give at least one --text");
  Workspace ws = Workspace::Open(o.workspace, Workspace::Mode::kReadOnly);
  FieldFiles field = ReadField(ws.Path("field"));
  const auto encoder = text::TextEncoder::Load(text::ResolveTextModelDir(o.text_model_dir.string()));
  const std::string trained_with = field.info.value("text_model", nlohmann::json::object()).value("fingerprint", "");
  if (encoder->Fingerprint() != trained_with) {
    ThrowInput("the field was trained with the text model {} ({}) but {} ({}) is loaded; pass --text-model",
               field.info["text_model"].value("dir", "?"), trained_with, encoder->model_dir().string(),
               encoder->Fingerprint());
  }
  if (encoder->hidden_size() != field.config.text_hidden) ThrowInput("text model width differs from the field's");
  const splat::GaussianSet gaussians = splat::ReadGaussiansPly(ws.Path("gaussians/point_cloud.ply"));
  if (gaussians.size() != field.num_gaussians) {
    ThrowInput("gaussians/point_cloud.ply holds {} Gaussians but the field was trained on {}; run carf_train again",
               gaussians.size(), field.num_gaussians);
  }
  const std::vector<QueryView> views = o.camera_file.empty() ? WorkspaceViews(ws, o) : FileViews(o.camera_file);
  QueryResult result;
  result.out_dir = o.out_dir.empty() ? ws.Path("query") : o.out_dir;

  const FieldLayout layout = FieldLayout::Build(field.config, field.num_gaussians);
  FieldObjective<float> model(layout);
  const Mat<float> positions = NormalisedPositions(gaussians, field.positions);
  std::vector<RowVec<float>> cameras;
  for (const QueryView& v : views) cameras.push_back(StandardisedCamera(field.camera_stats, v.camera));
  cameras.push_back(RowVec<float>::Zero(kCameraDescriptorSize));  // the mean camera, for --export-ply

  std::map<std::string, std::string> trained;  // lower-case text -> id
  for (const auto& q : field.info.value("queries", nlohmann::json::array())) trained[Lower(q.value("text", ""))] = q.value("id", "");
  splat::RasterOptions raster;
  raster.render_depth = false;
  splat::RasterContext<float> context;
  splat::RasterOutput<float> output;
  int untrained = 0;
  for (const std::string& text : o.texts) {
    const auto it = trained.find(Lower(text));
    const std::string id = it != trained.end() ? it->second : fmt::format("t{:03d}", untrained++);
    const Mat<float> words = WordStates(*encoder, {}, text);
    const std::vector<std::vector<float>> logits = model.Logits(field.params.data(), positions, words, cameras);
    for (size_t v = 0; v < views.size(); ++v) {
      const QueryView& view = views[v];
      splat::RasterizeForward(splat::FeatureInputs(gaussians, logits[v].data(), 1), view.camera, raster, &context, &output);
      const int w = output.width, h = output.height;
      cv::Mat mask(h, w, CV_8UC1), heat_in(h, w, CV_8UC1), overlay(h, w, CV_8UC3);
      size_t inside = 0;
      double max_logit = -1e30;
      const size_t plane = static_cast<size_t>(w) * static_cast<size_t>(h);
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          const size_t p = static_cast<size_t>(y) * w + x;
          const float m = output.image[p];
          const bool in = output.alpha[p] > 0 && m >= 0;
          max_logit = std::max(max_logit, static_cast<double>(m));
          inside += in;
          mask.at<uint8_t>(y, x) = in ? 255 : 0;
          heat_in.at<uint8_t>(y, x) = static_cast<uint8_t>(std::lround(255.0 / (1.0 + std::exp(-m))));
          cv::Vec3b& px = overlay.at<cv::Vec3b>(y, x);
          for (int c = 0; c < 3; ++c) {
            const float photo = view.rgb.empty() ? 0.0f : view.rgb[static_cast<size_t>(c) * plane + p];
            // BGR; the mask tints red.
            const float tint = c == 0 ? 1.0f : 0.0f;
            const float value = in ? 0.5f * photo + 0.5f * tint : photo;
            px[2 - c] = static_cast<uint8_t>(std::lround(std::clamp(value, 0.0f, 1.0f) * 255.0f));
          }
        }
      }
      QueryViewResult row;
      row.query_id = id;
      row.text = text;
      row.view = view.name;
      row.area_fraction = static_cast<double>(inside) / static_cast<double>(plane);
      row.max_logit = max_logit;
      if (o.keep_masks) {
        row.mask = masks::MaskImage(w, h);
        for (int y = 0; y < h; ++y) std::copy_n(mask.ptr<uint8_t>(y), w, row.mask.pixels.begin() + static_cast<std::ptrdiff_t>(y) * w);
      }
      result.rows.push_back(row);
      if (o.write_images) {
        const std::string stem = fs::path(view.name).replace_extension().string();
        cv::Mat heat;
        cv::applyColorMap(heat_in, heat, cv::COLORMAP_JET);
        WritePng(result.out_dir / id / (stem + "_mask.png"), mask);
        WritePng(result.out_dir / id / (stem + "_heat.png"), heat);
        WritePng(result.out_dir / id / (stem + "_overlay.png"), overlay);
      }
    }
    if (!o.export_ply.empty()) {
      const std::vector<float>& m = logits.back();
      std::vector<size_t> keep;
      for (size_t i = 0; i < m.size(); ++i) {
        if (m[i] >= 0) keep.push_back(i);
      }
      splat::GaussianSet subset;
      subset.sh_degree = gaussians.sh_degree;
      subset.Resize(keep.size());
      const size_t k = static_cast<size_t>(gaussians.num_sh_coeffs()) * 3;
      for (size_t j = 0; j < keep.size(); ++j) {
        const size_t i = keep[j];
        std::copy_n(&gaussians.means[i * 3], 3, &subset.means[j * 3]);
        std::copy_n(&gaussians.log_scales[i * 3], 3, &subset.log_scales[j * 3]);
        std::copy_n(&gaussians.rotations[i * 4], 4, &subset.rotations[j * 4]);
        subset.logit_opacities[j] = gaussians.logit_opacities[i];
        std::copy_n(&gaussians.sh[i * k], k, &subset.sh[j * k]);
      }
      fs::path path = o.export_ply;
      if (o.texts.size() > 1) path = path.parent_path() / (path.stem().string() + "_" + id + path.extension().string());
      if (!path.parent_path().empty()) fs::create_directories(path.parent_path());
      splat::WriteGaussiansPly(subset, path);
      result.exported.emplace_back(path, keep.size());
    }
  }
  return result;
}

}  // namespace carf::refer
