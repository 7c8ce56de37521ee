// The small valid inputs of seed_models.h, each built once through the
// toolkit's own writers into a private folder and read back as bytes.
#include "seed_models.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/database.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/core/files.h"
#include "carf/core/workspace.h"
#include "carf/gs_train/checkpoint_io.h"
#include "carf/masks/coco_rle.h"
#include "carf/refer/field_io.h"
#include "carf/splat/ply_io.h"
#include "colmap/model_factory.h"
#include "text/text_test_util.h"

namespace carf::fuzz {
namespace {

namespace fs = std::filesystem;

// A private folder for the writers, removed at exit.
const fs::path& WorkDir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("carf_fuzz_seeds_" + std::to_string(::getpid()));
    fs::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(WorkDir(), ec);
    });
    return d;
  }();
  return dir;
}

FileSet ReadFolder(const fs::path& dir) {
  FileSet files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).generic_string()] = ReadFile(e.path());
  }
  return files;
}

splat::GaussianSet ThreeGaussians() {
  splat::GaussianSet g;
  g.sh_degree = 1;
  g.Resize(3);
  for (size_t i = 0; i < g.size(); ++i) {
    g.means[3 * i] = 0.1f * static_cast<float>(i);
    g.means[3 * i + 2] = 2.0f;
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = -2.0f;
    g.logit_opacities[i] = 0.5f;
    for (int c = 0; c < g.num_sh_coeffs() * 3; ++c) {
      g.sh[i * static_cast<size_t>(g.num_sh_coeffs()) * 3 + static_cast<size_t>(c)] = 0.01f * static_cast<float>(c);
    }
  }
  return g;
}

refer::FieldFiles TinyFieldFiles() {
  refer::FieldConfig config;
  config.feature_dim = 2;
  config.dim = 4;
  config.text_hidden = 4;
  config.feature_mlp = {4};
  config.position_mlp = {4};
  config.text_mlp = {4};
  config.camera_mlp = {4};
  refer::FieldFiles field;
  field.config = config;
  field.num_gaussians = 3;
  const refer::FieldLayout layout = refer::FieldLayout::Build(config, field.num_gaussians);
  refer::InitialiseParams(layout, 3, &field.params);
  for (size_t k = 0; k < field.camera_stats.scale.size(); ++k) field.camera_stats.scale[k] = 1.0f;
  field.info = {{"queries", {{{"id", "q000"}, {"text", "the white bowl"}}}}};
  return field;
}

}  // namespace

const FileSet& TinyColmapModel() {
  static const FileSet files = [] {
    const colmap::Reconstruction rec = colmap::testing::MakeRandomReconstruction(7, 3, 8);
    colmap::WriteReconstruction(rec, WorkDir() / "model_bin", colmap::ModelFormat::kBinary);
    colmap::WriteReconstruction(rec, WorkDir() / "model_txt", colmap::ModelFormat::kText);
    FileSet out = ReadFolder(WorkDir() / "model_bin");
    for (auto& [name, content] : ReadFolder(WorkDir() / "model_txt")) out[name] = content;
    return out;
  }();
  return files;
}

const FileSet& TinyPinholeCameras() {
  static const FileSet files = [] {
    colmap::Reconstruction rec;
    rec.cameras[1] = colmap::Camera::Pinhole(1, 64, 48, 60, 62, 32, 24);
    for (int i = 0; i < 2; ++i) {
      colmap::Image image;
      image.image_id = static_cast<colmap::image_t>(i + 1);
      image.camera_id = 1;
      image.name = "view_00" + std::to_string(i) + ".png";
      image.cam_from_world_translation = Eigen::Vector3d(0.1 * i, 0, 3);
      rec.images[image.image_id] = image;
    }
    std::ostringstream cameras, images;
    colmap::WriteCamerasText(rec.cameras, cameras);
    colmap::WriteImagesText(rec.images, images);
    return FileSet{{"cameras.txt", cameras.str()}, {"images.txt", images.str()}};
  }();
  return files;
}

const std::string& TinyDatabase() {
  static const std::string bytes = [] {
    const fs::path path = WorkDir() / "database.db";
    {
      colmap::Database db(path, colmap::Database::Mode::kReadWrite);
      const colmap::Reconstruction rec = colmap::testing::MakeRandomReconstruction(7, 3, 8);
      int k = 0;
      for (const auto& [id, camera] : rec.cameras) {
        if (k++ < 2) db.WriteCamera(camera);
      }
      for (const auto& [id, image] : rec.images) {
        db.WriteImage({image.image_id, image.name, static_cast<colmap::camera_t>(image.image_id % 2 + 1)});
      }
      db.WriteTwoViewGeometry({1, 2, 40, 2});
      db.WriteTwoViewGeometry({2, 3, 25, 3});
    }
    return ReadFile(path);
  }();
  return bytes;
}

const std::string& TinyPly() {
  static const std::string bytes = [] {
    std::ostringstream out;
    splat::WriteGaussiansPly(ThreeGaussians(), out);
    return out.str();
  }();
  return bytes;
}

const FileSet& TinyTextModel() {
  static const FileSet files = [] {
    text::testing::TinyBertSpec spec;
    spec.layers = 1;
    spec.hidden = 8;
    spec.intermediate = 8;
    spec.max_positions = 8;
    text::testing::WriteTinyBert(WorkDir() / "text_model", spec);
    return ReadFolder(WorkDir() / "text_model");
  }();
  return files;
}

const FileSet& TinyQueries() {
  static const FileSet files = {
      {"queries.txt", "# id\ttext\tobject\nq000\tthe white bowl left of the chopsticks\tbowl\n"
                      "q001\tthe red cup\tcup\nthe checkered thing\n"},
      {"queries.json",
       R"({"format": "carf-queries", "version": 1, "queries": [)"
       R"({"id": "q000", "text": "the white bowl", "object": "bowl", "token_ids": null, "embedding": null},)"
       R"({"id": "q001", "text": "the red cup", "object": null, "token_ids": null, "embedding": null}]})"}};
  return files;
}

const FileSet& TinyMasks() {
  static const FileSet files = [] {
    cv::Mat mask(6, 8, CV_8UC1, cv::Scalar(0));
    mask(cv::Rect(2, 1, 4, 3)).setTo(255);
    std::vector<uint8_t> png;
    cv::imencode(".png", mask, png);
    FileSet f;
    f["mask.png"] = std::string(png.begin(), png.end());
    f["candidates.json"] =
        R"({"format": "carf-mask-candidates", "version": 1, "entries": [)"
        R"({"query": "q000", "image": "view_000.png", "candidates": [)"
        R"({"file": "q000/view_000_0.png", "confidence": 0.9}, {"file": "q000/view_000_1.png", "confidence": 0.4}]}]})";
    // RLE in both spellings and a polygon, as pycocotools writes them.
    const nlohmann::json rle = {{"size", {6, 8}}, {"counts", {8, 4, 2, 4, 30}}};
    const nlohmann::json compressed = {{"size", {6, 8}}, {"counts", masks::CompressRleCounts({8, 4, 4, 4, 28})}};
    const nlohmann::json coco = {
        {"images", {{{"id", 1}, {"file_name", "view_000.png"}, {"width", 8}, {"height", 6}}}},
        {"categories", {{{"id", 1}, {"name", "bowl"}}}},
        {"annotations",
         {{{"image_id", 1}, {"query_id", "q000"}, {"segmentation", rle}, {"score", 0.9}},
          {{"image_id", 1}, {"query", "the red cup"}, {"segmentation", compressed}, {"score", 0.5}},
          {{"file_name", "view_000.png"}, {"query_id", "q001"},
           {"segmentation", {{1, 1, 6, 1, 6, 5, 1, 5}}}}}}};
    f["coco.json"] = coco.dump();
    f["reflerf.json"] =
        R"({"object": [{"category": "bowl", "segmentation": "mask.png", "sentence": ["the white bowl", "a bowl"]},)"
        R"( {"category": "cup", "segmentation": "mask.png", "sentence": ["the red cup"]}]})";
    return f;
  }();
  return files;
}

const std::string& TinyPairs() {
  static const std::string text =
      "view_a\tview_b\toverlap\tshared_points\toverlap_min\tjaccard\n"
      "frame_0.jpg\tframe_1.jpg\t0.5\t40\t0.25\t0.2\nframe_1.jpg\tframe_2.jpg\t0.75\t12\t0.5\t0.125\n";
  return text;
}

const std::string& TinyWorkspaceManifest() {
  static const std::string bytes = [] {
    const fs::path root = WorkDir() / "ws";
    {
      Workspace ws = Workspace::Open(root, Workspace::Mode::kCreate);
      StageRecord record;
      record.status = StageStatus::kDone;
      record.flags = {{"steps", 2000}, {"quick", true}};
      record.inputs = {{"images", "fnv1a64:0123456789abcdef"}};
      record.results = {{"num_gaussians", 3}};
      record.seconds = 1.5;
      ws.RecordSuccess("sfm", record);
      ws.RecordFailure("pretrain", "out of memory");
      ws.SetEntry("split", {{"test_views", {"frame_2.jpg"}}, {"source", "every 8th image"}});
    }
    return ReadFile(root / "workspace.json");
  }();
  return bytes;
}

const std::string& TinyPretrainCheckpoint() {
  static const std::string bytes = [] {
    gs_train::TrainerState state;
    state.Initialise(ThreeGaussians(), 5);
    state.step = 10;
    state.view_order = {2, 0, 1};
    state.view_cursor = 1;
    std::ostringstream out;
    gs_train::WriteCheckpoint(state, {{"steps", 2000}}, out);
    return out.str();
  }();
  return bytes;
}

const std::string& TinyFieldCheckpointMatch() {
  static const std::string text = R"({"options": {"steps": 400}, "inputs": {"gaussians": "fnv1a64:00"}})";
  return text;
}

size_t TinyFieldNumParams() { return TinyFieldFiles().params.size(); }

const FileSet& TinyField() {
  static const FileSet files = [] {
    const fs::path dir = WorkDir() / "field";
    const refer::FieldFiles field = TinyFieldFiles();
    refer::WriteField(dir, field);
    const refer::FieldLayout layout = refer::FieldLayout::Build(field.config, field.num_gaussians);
    refer::TrainerState state = refer::InitialTrainerState(layout, 3);
    state.step = 4;
    refer::WriteTrainerCheckpoint(dir / "checkpoint" / "state.bin", state,
                                  nlohmann::json::parse(TinyFieldCheckpointMatch()));
    return ReadFolder(dir);
  }();
  return files;
}

const std::string& TinyViewList() {
  static const std::string text = "# held out\nframe_2.jpg\nframe_5\n\n";
  return text;
}

}  // namespace carf::fuzz
