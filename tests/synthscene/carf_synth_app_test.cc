// End-to-end tests of the carf_synth executable on a small scene.
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/synthscene/scene_geometry.h"
#include "synthscene/sdf_reference.h"
#include "synthscene/text_resolver.h"
#include "testing/test_util.h"

namespace carf::synth {
namespace {

namespace fs = std::filesystem;
using carf::testing::Quote;
using carf::testing::RunCommand;
using json = nlohmann::json;

const char* kSmallFlags =
    "--seed 5 --views 8 --width 96 --height 72 --shadow-samples 2 --test-every 4 --candidates 3 --objects 6";

std::string Synth() { return Quote(carf::testing::BinDir() / "carf_synth"); }

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Every regular file under dir, by relative path, with its content.
std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = Slurp(e.path());
  }
  return files;
}

class CarfSynthApp : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new carf::testing::TempDir();
    const auto r = RunCommand(Synth() + " " + kSmallFlags + " --out " + Quote(Scene()));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    scene_json_ = json::parse(Slurp(Scene() / "ground_truth" / "scene.json"));
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path Scene() { return dir_->path() / "scene"; }

  static std::vector<testing::RefObject> Objects() {
    std::vector<testing::RefObject> out;
    for (const json& o : scene_json_["objects"]) {
      testing::RefObject r;
      r.id = o["id"];
      r.shape = o["shape"];
      r.colour = o["colour"];
      r.pattern = o["pattern"];
      r.size = o["size"];
      r.material = o["material"];
      r.x = o["base"][0].get<double>();
      r.y = o["base"][1].get<double>();
      r.height = o["height"].get<double>();
      r.volume = o["volume"].get<double>();
      out.push_back(r);
    }
    return out;
  }

  static std::vector<testing::RefShape> Shapes() {
    static const std::map<std::string, int> kKinds = {
        {"sphere", 0}, {"box", 1}, {"cylinder", 2}, {"cone", 3}, {"torus", 4}};
    std::vector<testing::RefShape> out;
    for (const json& o : scene_json_["objects"]) {
      testing::RefShape s;
      s.kind = kKinds.at(o["shape"]);
      s.base = Eigen::Vector3d(o["base"][0].get<double>(), o["base"][1].get<double>(), o["base"][2].get<double>());
      s.yaw = o["yaw"].get<double>();
      const json& d = o["dims"];
      auto f = [&](const char* key) { return d[key].get<double>(); };
      switch (s.kind) {
        case 0: s.dims = Eigen::Vector3d(f("radius"), 0, 0); break;
        case 1: s.dims = Eigen::Vector3d(f("half_x"), f("half_y"), f("half_z")); break;
        case 2: s.dims = Eigen::Vector3d(f("radius"), f("height"), 0); break;
        case 3: s.dims = Eigen::Vector3d(f("base_radius"), f("height"), 0); break;
        case 4: s.dims = Eigen::Vector3d(f("major_radius"), f("minor_radius"), 0); break;
      }
      out.push_back(s);
    }
    return out;
  }

  static carf::testing::TempDir* dir_;
  static json scene_json_;
};

carf::testing::TempDir* CarfSynthApp::dir_ = nullptr;
json CarfSynthApp::scene_json_;

TEST_F(CarfSynthApp, WritesTheDocumentedLayout) {
  const fs::path s = Scene();
  for (int v = 0; v < 8; ++v) EXPECT_TRUE(fs::exists(s / "images" / fmt::format("view_{:03d}.jpg", v)));
  for (const char* f : {"queries.txt", "README.md", "ground_truth/sparse/cameras.txt", "ground_truth/sparse/images.txt",
                        "ground_truth/sparse/points3D.txt", "ground_truth/test_views.txt",
                        "ground_truth/queries.json", "ground_truth/pseudo_masks.json",
                        "masks_candidates/candidates.json"}) {
    EXPECT_TRUE(fs::exists(s / f)) << f;
  }
  EXPECT_EQ(Slurp(s / "ground_truth" / "test_views.txt"), "view_000.jpg\nview_004.jpg\n");
  const colmap::Reconstruction rec = colmap::ReadReconstruction(s / "ground_truth" / "sparse");
  ASSERT_EQ(rec.cameras.size(), 1u);
  EXPECT_EQ(rec.cameras.begin()->second.ModelName(), "PINHOLE");
  EXPECT_EQ(rec.cameras.begin()->second.width, 96u);
  EXPECT_EQ(rec.images.size(), 8u);
  EXPECT_TRUE(rec.points3D.empty());
  // Instance masks for every object and view.
  for (const json& o : scene_json_["objects"]) {
    for (int v = 0; v < 8; ++v) {
      EXPECT_TRUE(fs::exists(s / "ground_truth" / "instance_masks" / o["id"].get<std::string>() /
                             fmt::format("view_{:03d}.png", v)));
    }
  }
  // Candidates: files exist, confidences in (0, 1), K = 3 per entry.
  const json cands = json::parse(Slurp(s / "masks_candidates" / "candidates.json"));
  ASSERT_FALSE(cands["entries"].empty());
  for (const json& e : cands["entries"]) {
    EXPECT_EQ(e["candidates"].size(), 3u);
    for (const json& c : e["candidates"]) {
      EXPECT_TRUE(fs::exists(s / "masks_candidates" / c["file"].get<std::string>()));
      EXPECT_GT(c["confidence"].get<double>(), 0.0);
      EXPECT_LT(c["confidence"].get<double>(), 1.0);
    }
  }
}

// A pixel is in an object's mask exactly when the ray through its centre
// (COLMAP convention, true cameras from ground_truth/sparse) first hits that
// object. The rays are cast here with an independent sphere tracer over the
// objects of scene.json; only silhouette pixels may disagree.
TEST_F(CarfSynthApp, MasksAgreeWithRayHits) {
  const colmap::Reconstruction rec = colmap::ReadReconstruction(Scene() / "ground_truth" / "sparse");
  const colmap::Camera& cam = rec.cameras.begin()->second;
  const auto shapes = Shapes();
  int pixels = 0, agree = 0, object_pixels = 0;
  for (const auto& [id, image] : rec.images) {
    const std::string stem = fs::path(image.name).stem().string();
    const cv::Mat inst = cv::imread((Scene() / "ground_truth" / "instances" / (stem + ".png")).string(),
                                    cv::IMREAD_UNCHANGED);
    ASSERT_EQ(inst.type(), CV_8UC1);
    ASSERT_EQ(inst.cols, 96);
    const Eigen::Matrix3d r = image.cam_from_world_rotation.toRotationMatrix();
    const Eigen::Vector3d centre = -r.transpose() * image.cam_from_world_translation;
    for (int y = 0; y < inst.rows; ++y) {
      for (int x = 0; x < inst.cols; ++x) {
        const Eigen::Vector3d d_cam((x + 0.5 - cam.PrincipalX()) / cam.FocalX(), (y + 0.5 - cam.PrincipalY()) / cam.FocalY(), 1);
        const Eigen::Vector3d d = (r.transpose() * d_cam).normalized();
        const int hit = testing::SphereTrace(shapes, centre, d, 5.0);
        const int label = inst.at<uint8_t>(y, x);
        ++pixels;
        object_pixels += label > 0;
        if (label == hit + 1) {
          ++agree;
          continue;
        }
        // A disagreement must sit on a silhouette: some 4-neighbour differs.
        bool edge = false;
        for (auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
          const int xx = std::clamp(x + dx, 0, inst.cols - 1), yy = std::clamp(y + dy, 0, inst.rows - 1);
          edge |= inst.at<uint8_t>(yy, xx) != label;
        }
        EXPECT_TRUE(edge) << image.name << " pixel " << x << "," << y << " label " << label << " ray " << hit + 1;
      }
    }
    // Per-object masks are the label map split by label.
    for (size_t k = 0; k < shapes.size(); ++k) {
      const cv::Mat m = cv::imread((Scene() / "ground_truth" / "instance_masks" /
                                    scene_json_["objects"][k]["id"].get<std::string>() / (stem + ".png")).string(),
                                   cv::IMREAD_UNCHANGED);
      ASSERT_FALSE(m.empty());
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x)
          ASSERT_EQ(m.at<uint8_t>(y, x) != 0, inst.at<uint8_t>(y, x) == static_cast<int>(k) + 1);
    }
  }
  EXPECT_GT(object_pixels, pixels / 50) << "objects should be visible";
  EXPECT_GE(agree, pixels * 99 / 100) << agree << " of " << pixels;
}

TEST_F(CarfSynthApp, EveryQueryNamesExactlyItsObject) {
  std::istringstream lines(Slurp(Scene() / "queries.txt"));
  const auto objects = Objects();
  std::string line;
  int queries = 0;
  std::set<std::string> ids, described;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cols;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, '\t');) cols.push_back(c);
    ASSERT_EQ(cols.size(), 3u) << line;
    EXPECT_TRUE(ids.insert(cols[0]).second) << "duplicate id " << cols[0];
    std::string error;
    const auto hits = testing::ResolveText(cols[1], objects, &error);
    EXPECT_TRUE(error.empty()) << error;
    ASSERT_EQ(hits.size(), 1u) << line;
    EXPECT_EQ(hits[0], cols[2]) << line;
    described.insert(cols[2]);
    ++queries;
  }
  EXPECT_GE(queries, 3 * static_cast<int>(objects.size()));
  EXPECT_EQ(described.size(), objects.size());
}

double IoU(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat i, u;
  cv::bitwise_and(a, b, i);
  cv::bitwise_or(a, b, u);
  const int nu = cv::countNonZero(u);
  return nu == 0 ? 1.0 : static_cast<double>(cv::countNonZero(i)) / nu;
}

TEST_F(CarfSynthApp, PseudoMasksAreNoisyAndOnlyOnTrainingViews) {
  const json log = json::parse(Slurp(Scene() / "ground_truth" / "pseudo_masks.json"));
  std::map<std::string, std::string> target_of;
  for (const json& q : json::parse(Slurp(Scene() / "ground_truth" / "queries.json"))) target_of[q["id"]] = q["object"];
  int target_masks = 0, exact = 0;
  double iou_sum = 0;
  for (const auto& [qid, views] : log.items()) {
    EXPECT_FALSE(views.contains("view_000.jpg")) << "test views get no pseudo masks";
    EXPECT_FALSE(fs::exists(Scene() / "masks" / qid / "view_000.png"));
    EXPECT_FALSE(fs::exists(Scene() / "masks" / qid / "view_004.png"));
    for (const auto& [name, kind] : views.items()) {
      const std::string stem = fs::path(name).stem().string();
      const fs::path file = Scene() / "masks" / qid / (stem + ".png");
      const bool has_file = fs::exists(file);
      EXPECT_EQ(has_file, kind == "target" || kind == "distractor") << qid << " " << name << " " << kind;
      if (!has_file) continue;
      const cv::Mat m = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
      const cv::Mat gt = cv::imread((Scene() / "ground_truth" / "instance_masks" / target_of[qid] / (stem + ".png")).string(),
                                    cv::IMREAD_UNCHANGED);
      ASSERT_EQ(m.size(), gt.size());
      const double iou = IoU(m, gt);
      if (kind == "target") {
        ++target_masks;
        iou_sum += iou;
        exact += iou == 1.0;
        EXPECT_GT(iou, 0.2) << qid << " " << name;
      } else {
        EXPECT_LT(iou, 0.3) << "a distractor mask lies on another object";
      }
    }
  }
  ASSERT_GT(target_masks, 20);
  const double mean = iou_sum / target_masks;
  EXPECT_GT(mean, 0.6);
  EXPECT_LT(mean, 0.98) << "pseudo masks must not be ground truth";
  EXPECT_LT(exact, target_masks / 2);
}

// The solids read back from the scene.json carf_synth wrote are the objects it
// placed (the independent parse above).
TEST_F(CarfSynthApp, SceneShapesReadBackAsPlaced) {
  const std::vector<SceneShape> read = ReadSceneShapes(Scene() / "ground_truth" / "scene.json");
  const auto ref = Shapes();
  ASSERT_EQ(read.size(), ref.size());
  for (size_t k = 0; k < ref.size(); ++k) {
    EXPECT_EQ(read[k].id, scene_json_["objects"][k]["id"].get<std::string>());
    EXPECT_EQ(read[k].label, static_cast<int>(k) + 1);
    EXPECT_EQ(static_cast<int>(read[k].shape.kind), ref[k].kind);
    EXPECT_EQ(read[k].shape.base, ref[k].base);
    EXPECT_EQ(read[k].shape.dims, ref[k].dims);
    EXPECT_EQ(read[k].shape.yaw, ref[k].yaw);
  }
}

TEST_F(CarfSynthApp, ABrokenSceneFileIsAnInputErrorNamingTheObject) {
  carf::testing::TempDir dir;
  auto with = [&](const std::function<void(json&)>& edit) {
    json j = scene_json_;
    edit(j);
    const fs::path f = dir / "scene.json";
    std::ofstream(f) << j.dump();
    return f;
  };
  const std::vector<std::pair<std::function<void(json&)>, std::string>> cases = {
      {[](json& j) { j["format"] = "other"; }, "not a carf-synth-scene"},
      {[](json& j) { j["objects"][1]["shape"] = "pyramid"; }, "unknown shape 'pyramid'"},
      {[](json& j) { j["objects"][1]["dims"] = json::object(); }, "dims"},
      {[](json& j) { j["objects"][0]["base"] = {1, 2}; }, "'base'"},
      {[](json& j) { j["objects"][0]["yaw"] = "north"; }, "'yaw'"},
  };
  for (const auto& [edit, words] : cases) {
    try {
      ReadSceneShapes(with(edit));
      ADD_FAILURE() << "accepted: " << words;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
  json j = scene_json_;
  j["objects"][2]["dims"][j["objects"][2]["dims"].begin().key()] = -0.1;
  std::ofstream(dir / "neg.json") << j.dump();
  EXPECT_THROW(ReadSceneShapes(dir / "neg.json"), InputError);
  std::ofstream(dir / "cut.json") << scene_json_.dump().substr(0, 200);
  EXPECT_THROW(ReadSceneShapes(dir / "cut.json"), InputError);
}

TEST(CarfSynthCli, HelpListsFlagsAndExitsZero) {
  const auto r = RunCommand(Synth() + " --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("--seed"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--candidates"), std::string::npos) << r.output;
}

TEST_F(CarfSynthApp, DeterministicBySeed) {
  const auto first = Snapshot(Scene());
  // Same flags again over the same folder: byte-identical.
  auto r = RunCommand(Synth() + " " + kSmallFlags + " --overwrite --out " + Quote(Scene()));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto second = Snapshot(Scene());
  ASSERT_EQ(first.size(), second.size());
  for (const auto& [path, content] : first) {
    ASSERT_TRUE(second.count(path)) << path;
    EXPECT_TRUE(second.at(path) == content) << path << " differs between runs with the same seed";
  }
  // Another seed: different images and queries.
  const fs::path other = dir_->path() / "other";
  std::string flags = kSmallFlags;
  flags.replace(flags.find("--seed 5"), 8, "--seed 6");
  r = RunCommand(Synth() + " " + flags + " --out " + Quote(other));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(Slurp(other / "images" / "view_001.jpg"), first.at("images/view_001.jpg"));
  EXPECT_NE(Slurp(other / "ground_truth" / "scene.json"), first.at("ground_truth/scene.json"));
}

TEST(CarfSynthFlags, BadInputExitsWithCodeTwoAndOneLine) {
  carf::testing::TempDir dir;
  const std::string out = " --out " + Quote(dir / "s");
  for (const std::string& flags : {std::string("--width 0") + out, std::string("--views 1") + out,
                                   std::string("--objects 40") + out, std::string("--no-such-flag") + out,
                                   std::string("--seed 3"), std::string("--p-empty 2") + out,
                                   std::string("--candidates -1") + out}) {
    const auto r = RunCommand(Synth() + " " + flags);
    EXPECT_EQ(r.exit_code, 2) << flags << ": " << r.output;
    std::string msg = r.output;
    while (!msg.empty() && msg.back() == '\n') msg.pop_back();
    EXPECT_FALSE(msg.empty()) << flags;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << flags << ": " << r.output;
  }
  EXPECT_FALSE(fs::exists(dir / "s"));
  // A non-empty folder that is not a carf_synth scene is never replaced.
  fs::create_directories(dir / "mine");
  { std::ofstream(dir / "mine" / "keep.txt") << "user data"; }
  for (const char* extra : {"", " --overwrite"}) {
    const auto r = RunCommand(Synth() + " --views 4 --width 32 --height 24 --out " + Quote(dir / "mine") + extra);
    EXPECT_EQ(r.exit_code, 2) << r.output;
  }
  EXPECT_EQ(Slurp(dir / "mine" / "keep.txt"), "user data");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir / "mine"), fs::directory_iterator()), 1);
}

}  // namespace
}  // namespace carf::synth
