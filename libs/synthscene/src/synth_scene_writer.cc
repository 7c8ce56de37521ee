#include "carf/synthscene/synth_scene_writer.h"

#include <chrono>
#include <mutex>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/log.h"
#include "carf/core/progress.h"
#include "carf/core/thread_pool.h"
#include "carf/synthscene/random.h"

namespace carf::synth {

using json = nlohmann::json;

void SynthOptions::Check() const {
  if (out_dir.empty()) ThrowInput("--out is required");
  scene.Check();
  cameras.Check();
  render.Check();
  masks.Check();
  if (test_every < 0) ThrowInput("--test-every must be >= 0, got {}", test_every);
  if (candidates < 0 || candidates > 16) ThrowInput("--candidates must be in [0, 16], got {}", candidates);
  if (jpeg_quality < 50 || jpeg_quality > 100) ThrowInput("--jpeg-quality must be in [50, 100], got {}", jpeg_quality);
  if (expressions.max_per_level < 1 || expressions.min_per_object < 1) ThrowInput("expression counts must be >= 1");
}

namespace {

constexpr int kMaxSceneAttempts = 100;

std::string Stem(const std::string& name) { return fs::path(name).stem().string(); }

std::string EncodeImage(const cv::Mat& image, const std::string& ext, int jpeg_quality) {
  std::vector<uchar> buf;
  std::vector<int> params;
  if (ext == "jpg") params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
  else params = {cv::IMWRITE_PNG_COMPRESSION, 9};
  if (!cv::imencode("." + ext, image, buf, params)) ThrowError("cannot encode a .{} image", ext);
  return std::string(buf.begin(), buf.end());
}

void WritePng(const fs::path& path, const cv::Mat& image) {
  fs::create_directories(path.parent_path());
  WriteFileAtomic(path, EncodeImage(image, "png", 0));
}

json DimsJson(const SceneObject& obj) {
  const Eigen::Vector3d& d = obj.shape.dims;
  switch (obj.shape.kind) {
    case ShapeKind::kSphere: return {{"radius", d.x()}};
    case ShapeKind::kBox: return {{"half_x", d.x()}, {"half_y", d.y()}, {"half_z", d.z()}};
    case ShapeKind::kCylinder: return {{"radius", d.x()}, {"height", d.y()}};
    case ShapeKind::kCone: return {{"base_radius", d.x()}, {"height", d.y()}};
    case ShapeKind::kTorus: return {{"major_radius", d.x()}, {"minor_radius", d.y()}};
  }
  return {};
}

json SceneJson(const Scene& scene, int attempt, const PinholeIntrinsics& k, const std::vector<View>& views,
               const std::vector<bool>& is_test, const SynthOptions& options) {
  json objects = json::array();
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    const Eigen::Vector3d c = o.shape.BoundCentre();
    objects.push_back({{"id", o.id},
                       {"label", i + 1},
                       {"shape", ShapeName(o.shape.kind)},
                       {"nouns", ShapeNouns(o.shape.kind)},
                       {"colour", ColourName(o.colour)},
                       {"pattern", PatternName(o.pattern)},
                       {"size", SizeName(o.size)},
                       {"material", MaterialName(o.material)},
                       {"base", {o.shape.base.x(), o.shape.base.y(), o.shape.base.z()}},
                       {"centre", {c.x(), c.y(), c.z()}},
                       {"yaw", o.shape.yaw},
                       {"dims", DimsJson(o)},
                       {"height", o.Height()},
                       {"volume", o.Volume()},
                       {"footprint_radius", o.shape.FootprintRadius()},
                       {"pattern_scale", o.pattern_scale}});
  }
  json view_list = json::array();
  for (size_t v = 0; v < views.size(); ++v) {
    const Eigen::Vector3d c = views[v].Centre();
    view_list.push_back({{"name", views[v].name}, {"test", static_cast<bool>(is_test[v])},
                         {"centre", {c.x(), c.y(), c.z()}}});
  }
  return {{"format", "carf-synth-scene"},
          {"version", 1},
          {"seed", scene.seed},
          {"scene_attempt", attempt},
          {"frame", "metric, +Z up, floor z = 0; object 'base' is the centre of its footprint"},
          {"room", {{"half_x", scene.room.x()}, {"half_y", scene.room.y()}, {"height", scene.room.z()}}},
          {"table", {{"half_x", scene.table.half_size.x()}, {"half_y", scene.table.half_size.y()},
                     {"top_height", scene.table.top_height}}},
          {"light", {{"centre", {scene.light.centre.x(), scene.light.centre.y(), scene.light.centre.z()}},
                     {"radius", scene.light.radius}, {"intensity", scene.light.intensity}}},
          {"intrinsics", {{"model", "PINHOLE"}, {"width", k.width}, {"height", k.height},
                          {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}}},
          {"render", {{"supersample", options.render.supersample}, {"shadow_samples", options.render.shadow_samples}}},
          {"test_every", options.test_every},
          {"objects", objects},
          {"views", view_list}};
}

colmap::Reconstruction TrueCameras(const PinholeIntrinsics& k, const std::vector<View>& views) {
  colmap::Reconstruction rec;
  colmap::Camera cam;
  cam.camera_id = 1;
  cam.model_id = colmap::CameraModelId::kPinhole;
  cam.width = static_cast<uint64_t>(k.width);
  cam.height = static_cast<uint64_t>(k.height);
  cam.params = {k.fx, k.fy, k.cx, k.cy};
  rec.cameras[1] = cam;
  for (size_t v = 0; v < views.size(); ++v) {
    colmap::Image im;
    im.image_id = static_cast<colmap::image_t>(v + 1);
    im.camera_id = 1;
    im.name = views[v].name;
    im.cam_from_world_rotation = Eigen::Quaterniond(views[v].cam_from_world_rotation).normalized();
    im.cam_from_world_translation = views[v].cam_from_world_translation;
    rec.images[im.image_id] = im;
  }
  return rec;
}

// Objects a segmenter could confuse with the target: same shape or colour.
std::vector<int> DistractorLabels(const Scene& scene, int target) {
  std::vector<int> labels;
  const SceneObject& t = scene.objects[target];
  for (size_t j = 0; j < scene.objects.size(); ++j) {
    if (static_cast<int>(j) == target) continue;
    const SceneObject& o = scene.objects[j];
    if (o.shape.kind == t.shape.kind || o.colour == t.colour) labels.push_back(static_cast<int>(j) + 1);
  }
  return labels;
}

std::string ReadmeText(const SynthOptions& options, const SynthSummary& s) {
  return fmt::format(
      "# Synthetic table-top scene (carf_synth)\n\n"
      "Generated by `carf_synth`, fully determined by its flags. Regenerate with\n\n"
      "    {}\n\n"
      "(from the repository root, with the build's `bin/` on PATH; add `--overwrite` to replace this folder).\n\n"
      "- {} views ({}x{}, PINHOLE), {} test views (every {}th, no pseudo masks)\n"
      "- {} objects on the table, {} referring expressions in `queries.txt` (`id<TAB>text<TAB>object`)\n"
      "- pseudo masks: {} on the target, {} on a distractor, {} views where the segmenter returned nothing\n\n"
      "Layout:\n\n"
      "    images/                 the photos (what a user has)\n"
      "    queries.txt             referring expressions with their target object\n"
      "    masks/<query>/<image>.png          pseudo masks for training views (0/255)\n"
      "    masks_candidates/       K candidate masks + candidates.json (only with --candidates K)\n"
      "    ground_truth/sparse/    true cameras, COLMAP text model (points3D.txt empty)\n"
      "    ground_truth/instances/<image>.png label map (0 background, k = object label)\n"
      "    ground_truth/instance_masks/<object>/<image>.png  per-object masks, every view\n"
      "    ground_truth/test_views.txt, scene.json, queries.json, pseudo_masks.json\n\n"
      "See docs/synth.md for the conventions.\n",
      options.command.empty() ? fmt::format("carf_synth --seed {} --out DIR", options.seed) : options.command,
      s.num_views, options.cameras.width, options.cameras.height, s.num_test_views, options.test_every,
      s.num_objects, s.num_queries, s.masks_target, s.masks_distractor, s.masks_empty);
}

void PrepareOutput(const SynthOptions& options) {
  const fs::path& out = options.out_dir;
  if (!fs::exists(out)) return;
  if (!fs::is_directory(out)) ThrowInput("--out {} exists and is not a directory", out.string());
  if (fs::is_empty(out)) return;
  if (!options.overwrite) {
    ThrowInput("--out {} exists and is not empty; pass --overwrite to replace an earlier carf_synth scene",
               out.string());
  }
  if (!fs::exists(out / "ground_truth" / "scene.json")) {
    ThrowInput("--out {} is not a carf_synth scene (no ground_truth/scene.json); refusing to replace it",
               out.string());
  }
}

}  // namespace

SynthSummary WriteSynthScene(const SynthOptions& options) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  options.Check();
  PrepareOutput(options);
  SynthSummary summary;

  // A scene whose every object can be referred to unambiguously.
  Scene scene;
  std::vector<Expression> expressions;
  int attempt = 0;
  for (; attempt < kMaxSceneAttempts; ++attempt) {
    scene = GenerateScene(options.scene, options.seed, attempt);
    Rng rng(HashKeys(options.seed, 0xE4935, static_cast<uint64_t>(attempt)));
    expressions = GenerateExpressions(scene, options.expressions, rng);
    if (!expressions.empty()) break;
  }
  if (expressions.empty()) {
    ThrowInput("no describable scene in {} attempts; try another --seed or fewer --objects", kMaxSceneAttempts);
  }
  summary.scene_attempt = attempt;
  summary.num_objects = static_cast<int>(scene.objects.size());
  summary.num_queries = static_cast<int>(expressions.size());

  const std::vector<View> views = MakeRingViews(options.cameras, scene, options.seed);
  const PinholeIntrinsics k = MakeIntrinsics(options.cameras);
  std::vector<bool> is_test(views.size(), false);
  for (size_t v = 0; v < views.size(); ++v) {
    is_test[v] = options.test_every > 0 && v % static_cast<size_t>(options.test_every) == 0;
    summary.num_test_views += is_test[v];
  }
  summary.num_views = static_cast<int>(views.size());

  const fs::path parent = options.out_dir.has_parent_path() ? options.out_dir.parent_path() : fs::path(".");
  fs::create_directories(parent);
  const fs::path staged = TempSiblingPath(options.out_dir);
  try {
    fs::create_directories(staged / "images");
    fs::create_directories(staged / "ground_truth" / "instances");

    // Render every view (rows in parallel inside RenderView).
    std::vector<cv::Mat> instances(views.size());
    const auto t_render = Clock::now();
    {
      ProgressBar bar("render", static_cast<int64_t>(views.size()));
      for (size_t v = 0; v < views.size(); ++v) {
        const RenderedView r = RenderView(scene, views[v], k, options.render, static_cast<int>(v));
        WriteFileAtomic(staged / "images" / views[v].name,
                        EncodeImage(r.bgr, options.cameras.image_extension, options.jpeg_quality));
        WritePng(staged / "ground_truth" / "instances" / (Stem(views[v].name) + ".png"), r.instance);
        instances[v] = r.instance;
        bar.Advance();
      }
      bar.Finish();
    }
    summary.render_seconds = std::chrono::duration<double>(Clock::now() - t_render).count();

    // Per-object masks for every view.
    for (size_t i = 0; i < scene.objects.size(); ++i) {
      for (size_t v = 0; v < views.size(); ++v) {
        WritePng(staged / "ground_truth" / "instance_masks" / scene.objects[i].id / (Stem(views[v].name) + ".png"),
                 LabelMask(instances[v], static_cast<int>(i) + 1));
      }
    }

    // Queries.
    std::vector<std::string> query_ids;
    {
      std::string text = fmt::format(
          "# CaRF synthetic scene, seed {}: {} referring expressions.\n# id<TAB>text<TAB>target object\n",
          options.seed, expressions.size());
      json queries = json::array();
      for (size_t q = 0; q < expressions.size(); ++q) {
        const Expression& e = expressions[q];
        query_ids.push_back(fmt::format("q{:03d}", q));
        text += query_ids.back() + "\t" + e.text + "\t" + e.object_id + "\n";
        json anchors = json::array();
        for (const Descriptor& a : e.anchors) anchors.push_back(scene.objects[MatchDescriptor(scene, a)[0]].id);
        json entry = {{"id", query_ids.back()}, {"text", e.text}, {"object", e.object_id},
                      {"level", e.level}, {"relation", RelationName(e.relation)}, {"anchors", anchors}};
        if (e.relation == Relation::kSuperlative) entry["superlative"] = SuperlativeName(e.superlative);
        queries.push_back(entry);
      }
      WriteFileAtomic(staged / "queries.txt", text);
      WriteFileAtomic(staged / "ground_truth" / "queries.json", queries.dump(2) + "\n");
    }

    // Pseudo masks (and candidates) per (query, training view). Views run in
    // parallel; each (query, view) has its own random stream and its own
    // files, so the result does not depend on scheduling.
    std::vector<std::vector<PseudoMaskKind>> kinds(expressions.size(), std::vector<PseudoMaskKind>(views.size()));
    std::vector<std::vector<std::vector<double>>> confidences(
        expressions.size(), std::vector<std::vector<double>>(views.size()));
    std::vector<std::vector<std::vector<std::string>>> origins(
        expressions.size(), std::vector<std::vector<std::string>>(views.size()));
    ThreadPool::Global().ParallelFor(0, static_cast<std::ptrdiff_t>(views.size()), [&](std::ptrdiff_t vi) {
      const size_t v = static_cast<size_t>(vi);
      if (is_test[v]) return;
      const std::string stem = Stem(views[v].name);
      for (size_t q = 0; q < expressions.size(); ++q) {
        const int target = scene.FindObject(expressions[q].object_id);
        const std::vector<int> distractors = DistractorLabels(scene, target);
        const uint64_t key = HashKeys(options.seed, 0x9A5C, q, v);
        const PseudoMask pm = MakePseudoMask(instances[v], target + 1, distractors, key, options.masks);
        kinds[q][v] = pm.kind;
        if (pm.HasMask()) WritePng(staged / "masks" / query_ids[q] / (stem + ".png"), pm.mask);
        if (options.candidates > 0) {
          const auto cands = MakeCandidateMasks(instances[v], target + 1, distractors, options.candidates,
                                                HashKeys(options.seed, 0xCA4D, q, v), options.masks);
          for (size_t c = 0; c < cands.size(); ++c) {
            WritePng(staged / "masks_candidates" / query_ids[q] / fmt::format("{}_{}.png", stem, c), cands[c].mask);
            confidences[q][v].push_back(cands[c].confidence);
            origins[q][v].push_back(cands[c].origin);
          }
        }
      }
    });

    json mask_log = json::object();
    json candidates = json::array();
    json candidate_origins = json::object();
    for (size_t q = 0; q < expressions.size(); ++q) {
      json per_view = json::object();
      for (size_t v = 0; v < views.size(); ++v) {
        if (is_test[v]) continue;
        per_view[views[v].name] = PseudoMaskKindName(kinds[q][v]);
        switch (kinds[q][v]) {
          case PseudoMaskKind::kTarget: ++summary.masks_target; break;
          case PseudoMaskKind::kDistractor: ++summary.masks_distractor; break;
          case PseudoMaskKind::kEmpty: ++summary.masks_empty; break;
          case PseudoMaskKind::kNotVisible: ++summary.masks_not_visible; break;
        }
        if (!confidences[q][v].empty()) {
          json list = json::array();
          for (size_t c = 0; c < confidences[q][v].size(); ++c) {
            list.push_back({{"file", fmt::format("{}/{}_{}.png", query_ids[q], Stem(views[v].name), c)},
                            {"confidence", confidences[q][v][c]}});
          }
          candidates.push_back({{"query", query_ids[q]}, {"image", views[v].name}, {"candidates", list}});
          candidate_origins[query_ids[q]][views[v].name] = origins[q][v];
        }
      }
      mask_log[query_ids[q]] = per_view;
    }
    WriteFileAtomic(staged / "ground_truth" / "pseudo_masks.json", mask_log.dump(2) + "\n");
    if (options.candidates > 0) {
      fs::create_directories(staged / "masks_candidates");
      WriteFileAtomic(staged / "masks_candidates" / "candidates.json",
                      json({{"format", "carf-mask-candidates"}, {"version", 1}, {"entries", candidates}}).dump(2) + "\n");
      WriteFileAtomic(staged / "ground_truth" / "candidate_origins.json", candidate_origins.dump(2) + "\n");
    }

    // Ground truth: cameras, test views, scene description.
    colmap::WriteReconstruction(TrueCameras(k, views), staged / "ground_truth" / "sparse", colmap::ModelFormat::kText);
    std::string test_list;
    for (size_t v = 0; v < views.size(); ++v) {
      if (is_test[v]) test_list += views[v].name + "\n";
    }
    WriteFileAtomic(staged / "ground_truth" / "test_views.txt", test_list);
    WriteFileAtomic(staged / "ground_truth" / "scene.json",
                    SceneJson(scene, attempt, k, views, is_test, options).dump(2) + "\n");
    WriteFileAtomic(staged / "README.md", ReadmeText(options, summary));

    ReplaceDirectory(staged, options.out_dir);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(staged, ec);
    throw;
  }
  summary.total_seconds = std::chrono::duration<double>(Clock::now() - t_start).count();
  return summary;
}

}  // namespace carf::synth
