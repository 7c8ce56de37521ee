// carf_eval end to end on the small synthetic workspace of the field tests:
// the scores equal a direct computation, layouts agree, views without ground
// truth are skipped, the per-Gaussian responses of the cross-view analysis
// match their naive definition,
// the pose check finds the identity, bad input leaves the workspace as it
// was, and the report renders in headless Chromium with every picture.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>

#include <Eigen/Geometry>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/stage_check.h"
#include "carf/eval/evaluate.h"
#include "carf/masks/mask_io.h"
#include "carf/eval/cross_view.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/query.h"
#include "carf/refer/train_stage.h"
#include "refer/workspace_scene.h"
#include "carf/splat/weight_cache.h"
#include "testing/test_util.h"

namespace carf::eval {
namespace {

namespace fs = std::filesystem;
using carf::testing::BinDir;
using carf::testing::Quote;
using carf::testing::RunCommand;
using carf::testing::TempDir;

const std::vector<std::string> kTestViews = {"view_00.png", "view_08.png"};  // every 8th of 16

// One trained field for the whole suite (training is the slow part).
class EvalStageTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    scene_ = new refer::testing::SceneWorkspace(refer::testing::MakeSceneWorkspace(dir_->path()));
    refer::testing::AddOriginalModelAndTruth(*scene_, truth_dir());
    refer::TrainStageOptions o;
    o.workspace = scene_->ws;
    o.text_model_dir = scene_->text_model;
    o.train.steps = 200;
    o.train.tau_every = 100;
    o.train.lr_field = 1e-2;
    o.checkpoint_every = 0;
    refer::RunTrainStage(o);
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete dir_;
  }
  static fs::path truth_dir() { return dir_->path() / "truth"; }
  EvalOptions Options() const {
    EvalOptions o;
    o.workspace = scene_->ws;
    o.ground_truth = truth_dir();
    o.text_model_dir = scene_->text_model;
    return o;
  }
  // The mean IoU over the test views of carf_query's masks of `text` against `object`'s truth.
  static double DirectIou(const fs::path& ws, const std::string& text, const std::string& object) {
    refer::QueryOptions q;
    q.workspace = ws;
    q.text_model_dir = scene_->text_model;
    q.write_images = false;
    q.keep_masks = true;
    q.texts = {text};
    const refer::QueryResult r = refer::RunQuery(q);
    double s = 0;
    for (const auto& row : r.rows) {
      const size_t v = static_cast<size_t>(std::find(scene_->view_names.begin(), scene_->view_names.end(), row.view) -
                                           scene_->view_names.begin());
      s += masks::MaskIoU(row.mask, scene_->truth.at(object)[v]);
    }
    return s / static_cast<double>(r.rows.size());
  }
  // Mean over queries of the IoU of carf_query's test-view masks against the truth.
  static double DirectMiou() {
    refer::QueryOptions q;
    q.workspace = scene_->ws;
    q.text_model_dir = scene_->text_model;
    q.write_images = false;
    q.keep_masks = true;
    const std::map<std::string, std::string> object = {{"the red chair", "chair"}, {"the chair left of the table", "chair"},
                                                       {"the wooden table", "table"}, {"the table near the window", "table"},
                                                       {"the small lamp", "lamp"}};
    double sum = 0;
    for (const auto& [text, obj] : object) {
      q.texts = {text};
      double s = 0;
      const refer::QueryResult r = refer::RunQuery(q);
      for (const auto& row : r.rows) {
        const size_t v = static_cast<size_t>(std::find(scene_->view_names.begin(), scene_->view_names.end(), row.view) -
                                             scene_->view_names.begin());
        s += masks::MaskIoU(row.mask, scene_->truth.at(obj)[v]);
      }
      sum += s / static_cast<double>(r.rows.size());
    }
    return sum / static_cast<double>(object.size());
  }
  static TempDir* dir_;
  static refer::testing::SceneWorkspace* scene_;
};

TempDir* EvalStageTest::dir_ = nullptr;
refer::testing::SceneWorkspace* EvalStageTest::scene_ = nullptr;

size_t Lines(const fs::path& f) {
  std::ifstream in(f);
  size_t n = 0;
  std::string line;
  while (std::getline(in, line)) ++n;
  return n;
}

TEST_F(EvalStageTest, ScoresEqualADirectComputationAndEveryFileIsWritten) {
  const EvalResult r = RunEval(Options());
  const nlohmann::json& f = r.summary["field"];
  EXPECT_EQ(r.out_dir, scene_->ws / "eval");
  EXPECT_EQ(r.summary["ground_truth"]["layout"], "instance_masks");
  EXPECT_EQ(f["scored"].get<size_t>(), 10u);  // 5 queries x 2 test views, every object in view
  EXPECT_EQ(f["skipped_no_truth"].get<size_t>(), 0u);
  EXPECT_NEAR(f["miou_queries"].get<double>(), DirectMiou(), 1e-9);
  // The field learnt something (an untrained one scores near 0). This short run's
  // result moves with the rounding: 0.39-0.56 over 1-4 threads.
  EXPECT_GT(f["miou_queries"].get<double>(), 0.3);
  // The pseudo masks of this workspace are the truth itself.
  EXPECT_DOUBLE_EQ(r.summary["pseudo_masks"]["miou_queries"].get<double>(), 1.0);
  EXPECT_GT(r.summary["pseudo_masks"]["scored"].get<size_t>(), 50u);
  // The test views have no pairs among themselves: the cross-view analysis uses pairs.tsv's best ones.
  EXPECT_EQ(r.summary["pairs_from"], "all pairs of pairs.tsv");
  EXPECT_EQ(r.summary["cross_view"]["pairs"].get<size_t>(), 16u);
  const double gv = r.summary["cross_view"]["gv_iou"].get<double>();
  EXPECT_GT(gv, 0.0);
  EXPECT_LE(gv, 1.0);
  EXPECT_EQ(Lines(r.out_dir / "per_view.csv"), 11u);
  EXPECT_EQ(Lines(r.out_dir / "per_query.csv"), 6u);
  for (const char* file : {"summary.json", "report.html", "report_files/photos/view_00.png", "report_files/q000/view_08_heat.png"}) {
    EXPECT_TRUE(fs::is_regular_file(r.out_dir / file)) << file;
  }
  // Recorded as a stage, nothing left in the staging area.
  const Workspace ws = Workspace::Open(scene_->ws, Workspace::Mode::kReadOnly);
  EXPECT_EQ(ws.Stage("eval").status, StageStatus::kDone);
  EXPECT_NEAR(ws.Stage("eval").results["miou_queries"].get<double>(), f["miou_queries"].get<double>(), 1e-12);
  // Every <img> of the page names a file that exists.
  const std::string html = ReadFile(r.out_dir / "report.html");
  const std::regex img("<img src='([^']+)'");
  size_t images = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), img); it != std::sregex_iterator(); ++it, ++images) {
    EXPECT_TRUE(fs::is_regular_file(r.out_dir / (*it)[1].str())) << (*it)[1].str();
  }
  EXPECT_EQ(images, 40u);  // 10 scored (query, view) x 4 pictures

  // Recorded with its inputs: --check says up to date until something it read changes.
  auto outcome = [](EvalOptions o) {
    o.check = true;
    return carf::testing::CheckLine([&] { RunEval(o); });
  };
  EXPECT_EQ(outcome(Options()), "eval: up to date");
  EvalOptions other = Options();
  other.top_k = 0.1;
  EXPECT_EQ(outcome(other), "eval: would run: flags changed: top_k (0.05 -> 0.1)");
  const std::string before = ReadFile(r.out_dir / "summary.json");
  EXPECT_EQ(RunEval(Options()).summary.dump(), nlohmann::json::parse(before).dump());  // skipped: same summary
  EXPECT_EQ(ReadFile(r.out_dir / "summary.json"), before);
}

TEST_F(EvalStageTest, AnotherLayoutGivesTheSameScoresAndMissingTruthIsSkipped) {
  const EvalResult a = RunEval(Options());
  // The same masks as one folder per query id, into --out (no stage record).
  const fs::path plain = dir_->path() / "plain";
  const std::map<std::string, std::string> object = {{"q000", "chair"}, {"q001", "chair"}, {"q002", "table"},
                                                     {"q003", "table"}, {"q004", "lamp"}};
  for (const auto& [q, obj] : object) {
    fs::create_directories(plain / q);
    for (const std::string& v : kTestViews) {
      fs::copy_file(truth_dir() / "instance_masks" / obj / v, plain / q / v, fs::copy_options::overwrite_existing);
    }
  }
  fs::create_directories(plain / "q777");  // a query the field does not know: warned, skipped
  fs::copy_file(truth_dir() / "instance_masks/chair/view_00.png", plain / "q777/view_00.png", fs::copy_options::overwrite_existing);
  fs::remove(plain / "q004/view_08.png");  // one view without ground truth
  EvalOptions o = Options();
  o.ground_truth = plain;
  o.out_dir = dir_->path() / "eval_plain";
  o.max_pairs = 0;
  const EvalResult b = RunEval(o);
  EXPECT_EQ(b.summary["ground_truth"]["layout"], "query_folders");
  EXPECT_EQ(b.summary["field"]["scored"].get<size_t>(), 9u);
  EXPECT_EQ(b.summary["field"]["skipped_no_truth"].get<size_t>(), 1u);
  ASSERT_FALSE(b.warnings.empty());
  EXPECT_NE(b.warnings.front().find("q777"), std::string::npos);
  EXPECT_TRUE(b.summary["cross_view"]["gv_iou"].is_null());
  EXPECT_TRUE(fs::is_regular_file(o.out_dir / "report.html"));
  // Queries q000..q003 have the same rows in both runs; their mean is unchanged.
  const std::string pa = ReadFile(a.out_dir / "per_view.csv"), pb = ReadFile(o.out_dir / "per_view.csv");
  for (const char* row : {"q000,chair,view_00.png", "q003,table,view_08.png"}) {
    const size_t ia = pa.find(row), ib = pb.find(row);
    ASSERT_NE(ia, std::string::npos);
    ASSERT_NE(ib, std::string::npos);
    EXPECT_EQ(pa.substr(ia, pa.find('\n', ia) - ia), pb.substr(ib, pb.find('\n', ib) - ib));
  }
}

TEST_F(EvalStageTest, RenderedResponsesAreTheWeightedMeansOfTheRenderedLogit) {
  // The naive definition, from the forward's captured compositing weights:
  // weight_i = sum_p w_i(p), response_i = sum_p w_i(p) M(p) / weight_i.
  const Workspace ws = Workspace::Open(scene_->ws, Workspace::Mode::kReadOnly);
  std::unique_ptr<refer::FieldPredictor> p = refer::FieldPredictor::Load(ws, scene_->text_model);
  const splat::RasterCamera& cam = scene_->cameras[3];
  const std::vector<float> logits = p->Logits("the wooden table", {cam}).front();
  const refer::FieldPredictor::Responses r = p->RenderedResponses(logits, cam);
  splat::RasterContext<float> ctx;
  splat::RasterOutput<float> out;
  splat::RasterizeForward(splat::FeatureInputs(p->gaussians(), logits.data(), 1), cam, splat::RasterOptions{}, &ctx, &out);
  splat::CompositingWeights w;
  splat::CaptureCompositingWeights(ctx, &w);
  std::vector<double> weight(logits.size(), 0.0), weighted(logits.size(), 0.0);
  for (size_t px = 0; px + 1 < w.offsets.size(); ++px) {
    for (uint64_t e = w.offsets[px]; e < w.offsets[px + 1]; ++e) {
      weight[w.ids[e]] += w.weights[e];
      weighted[w.ids[e]] += w.weights[e] * out.image[px];
    }
  }
  size_t visible = 0;
  for (size_t i = 0; i < logits.size(); ++i) {
    EXPECT_NEAR(r.weight[i], weight[i], 1e-4 * (1 + weight[i])) << i;
    if (weight[i] < kMinVisibleWeight) continue;
    ++visible;
    EXPECT_NEAR(r.response[i], weighted[i] / weight[i], 1e-3 * (1 + std::abs(weighted[i] / weight[i]))) << i;
  }
  EXPECT_GT(visible, 100u);
  // Across a view pair the cross-view measures are then below 1 even without CAM (occlusion, blending).
  const nlohmann::json cv = RunEval(Options()).summary["cross_view"];
  EXPECT_LT(cv["gv_iou"].get<double>(), 1.0);
  EXPECT_GT(cv["pearson"].get<double>(), 0.3);
}

// Ground truth with the scene's geometry in another frame (scale 2, a
// rotation, a shift; the true cameras moved with it): every blob's Gaussians
// fall in its sphere, the ground in none, and each query's 3D scores are the
// direct count of the predictor's selection against those owners.
TEST_F(EvalStageTest, ThreeDSelectionScoresCountTheSelectionAgainstTheTrueSolids) {
  const fs::path truth = dir_->path() / "truth_3d";
  fs::create_directories(truth);
  fs::copy(truth_dir() / "instance_masks", truth / "instance_masks", fs::copy_options::recursive);
  const double scale = 2.0;
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d shift(1, -2, 0.5);
  colmap::Reconstruction cams = colmap::ReadReconstruction(scene_->ws / "colmap/sparse/0");
  for (auto& [id, image] : cams.images) {
    const Eigen::Matrix3d r = image.cam_from_world_rotation.toRotationMatrix();
    const Eigen::Vector3d centre = -r.transpose() * image.cam_from_world_translation;
    const Eigen::Matrix3d r_truth = r * rot.transpose();
    image.cam_from_world_rotation = Eigen::Quaterniond(r_truth).normalized();
    image.cam_from_world_translation = -r_truth * (scale * rot * centre + shift);
  }
  fs::create_directories(truth / "sparse");
  colmap::WriteReconstruction(cams, truth / "sparse", colmap::ModelFormat::kText);
  const Eigen::Vector3d centres[3] = {{-0.7, 0.0, 0.0}, {0.7, 0.0, 0.0}, {0.0, 0.0, 0.75}};  // workspace_scene.h
  nlohmann::json objects = nlohmann::json::array();
  for (int k = 0; k < 3; ++k) {
    const double radius = scale * 0.25;
    const Eigen::Vector3d c = scale * rot * centres[k] + shift, base = c - Eigen::Vector3d(0, 0, radius);
    objects.push_back({{"id", refer::testing::kObjects[k]}, {"label", k + 1}, {"shape", "sphere"},
                       {"base", {base.x(), base.y(), base.z()}}, {"yaw", 0.3}, {"dims", {{"radius", radius}}}});
  }
  WriteFileAtomic(truth / "scene.json", nlohmann::json{{"format", "carf-synth-scene"}, {"objects", objects}}.dump(2));

  EvalOptions o = Options();
  o.ground_truth = truth;
  o.out_dir = dir_->path() / "eval_3d";
  o.max_pairs = 0;
  o.queries_file = dir_->path() / "unseen_3d.txt";  // a trained text under a new id selects as that query
  WriteFileAtomic(o.queries_file, "u_table\tthe wooden table\ttable\n");
  const EvalResult r = RunEval(o);
  ASSERT_TRUE(r.summary.contains("selection_3d")) << r.summary.dump(2);
  const nlohmann::json& g = r.summary["selection_3d"];
  for (const std::string& object : refer::testing::kObjects) EXPECT_EQ(g["object_gaussians"][object].get<size_t>(), 120u);
  EXPECT_EQ(g["background_gaussians"].get<size_t>(), 500u);
  EXPECT_EQ(g["queries"].get<size_t>(), 5u);

  const Workspace ws = Workspace::Open(scene_->ws, Workspace::Mode::kReadOnly);
  std::unique_ptr<refer::FieldPredictor> p = refer::FieldPredictor::Load(ws, scene_->text_model);
  const std::string csv = ReadFile(o.out_dir / "selection_3d.csv");
  double mean_recall = 0;
  for (const auto& [query, text, object] : {std::tuple{"q000", "the red chair", 0}, {"q002", "the wooden table", 1},
                                            {"q004", "the small lamp", 2}}) {
    const std::vector<uint32_t> selected = p->Selection(text);
    size_t hits = 0;
    for (uint32_t i : selected) hits += scene_->object_of[i] == object;
    const std::string row = fmt::format("{},{},{},120,{},", query, refer::testing::kObjects[object], selected.size(), hits);
    EXPECT_NE(csv.find(row), std::string::npos) << row << " not in\n" << csv;
    mean_recall += hits / 120.0 / 3;
  }
  EXPECT_GT(mean_recall, 0.3);  // the short training selects something of each object
  const nlohmann::json& u = r.summary["unseen"]["selection_3d"];
  EXPECT_EQ(u["queries"].get<size_t>(), 1u);
  const size_t at = csv.find("q002,");
  ASSERT_NE(at, std::string::npos);
  const std::string q002 = csv.substr(at + 4, csv.find('\n', at) - at - 4);
  EXPECT_NE(csv.find("u_table" + q002), std::string::npos) << csv;  // the same counts, listed after the trained
  EXPECT_NEAR(u["recall"].get<double>(), std::stod(q002.substr(q002.rfind(',', q002.rfind(',') - 1) + 1)), 1e-6);

  // Geometry without true cameras: a warning, no 3D scores.
  fs::remove_all(truth / "sparse");
  o.queries_file.clear();
  const EvalResult w = RunEval(o);
  EXPECT_FALSE(w.summary.contains("selection_3d"));
  ASSERT_FALSE(w.warnings.empty());
  EXPECT_NE(w.warnings.back().find("no 3D selection scores"), std::string::npos) << w.warnings.back();
}

// --queries: further phrasings scored as unseen text, apart from the trained
// queries (whose numbers do not move). A trained text under a new id scores
// as that query; another text as carf_query answers it; an object the truth
// lacks is not scored; ids of trained queries and missing files are refused.
TEST_F(EvalStageTest, UnseenPhrasingsAreScoredApartThroughTheFieldsTextModel) {
  EvalOptions base = Options();
  base.out_dir = dir_->path() / "eval_trained";
  const EvalResult trained = RunEval(base);
  const fs::path file = dir_->path() / "unseen.txt";
  WriteFileAtomic(file, "u_same\tthe red chair\tchair\nu_lamp\ta little lamp\tlamp\nu_sofa\tthe red chair\tsofa\n");
  EvalOptions o = base;
  o.out_dir = dir_->path() / "eval_unseen";
  o.queries_file = file;
  const EvalResult r = RunEval(o);
  EXPECT_EQ(r.summary["field"].dump(), trained.summary["field"].dump());
  const nlohmann::json& u = r.summary["unseen"];
  EXPECT_EQ(u["queries"].get<size_t>(), 3u);
  EXPECT_EQ(u["queries_scored"].get<size_t>(), 2u);  // no truth for a sofa
  std::map<std::string, double> miou;
  for (const auto& q : u["per_query"]) miou[q["id"].get<std::string>()] = q["miou"].get<double>();
  ASSERT_EQ(miou.size(), 2u);
  std::map<std::string, double> per_query;  // the trained run's q000, from its csv
  {
    std::ifstream in(base.out_dir / "per_query.csv");
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<std::string> cells;  // these texts hold no comma
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
      per_query[cells[0]] = std::stod(cells[5]);
    }
  }
  EXPECT_NEAR(miou.at("u_same"), per_query.at("q000"), 1e-6);
  EXPECT_NEAR(miou.at("u_lamp"), DirectIou(scene_->ws, "a little lamp", "lamp"), 1e-9);
  EXPECT_NEAR(u["miou_queries"].get<double>(), (miou.at("u_same") + miou.at("u_lamp")) / 2, 1e-12);
  EXPECT_EQ(u["miou_by_source"]["unseen.txt"].get<double>(), u["miou_queries"].get<double>());
  EXPECT_EQ(Lines(o.out_dir / "unseen.csv"), 4u);
  EXPECT_NE(ReadFile(o.out_dir / "report.html").find("unseen phrasings"), std::string::npos);

  auto refused = [&](const std::string& content, const std::string& part) {
    WriteFileAtomic(file, content);
    try {
      RunEval(o);
      ADD_FAILURE() << "expected InputError containing '" << part << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  refused("q001\tthe chair\tchair\n", "'q001' is a trained query");
  refused("u1\tthe chair\tchair\nu1\tthe lamp\tlamp\n", "duplicate");
  o.queries_file = dir_->path() / "missing.txt";
  EXPECT_THROW(RunEval(o), InputError);
}

// A field trained with --hold-out-queries: carf_eval scores the held-out
// phrasings as unseen text without being told.
TEST_F(EvalStageTest, HeldOutQueriesOfTheFieldAreScoredAsUnseen) {
  const fs::path ws = dir_->path() / "held_ws";
  fs::copy(scene_->ws, ws, fs::copy_options::recursive);
  fs::remove_all(ws / "field");
  fs::remove_all(ws / "eval");
  WriteFileAtomic(dir_->path() / "held.txt", "q001\n");
  refer::TrainStageOptions t;
  t.workspace = ws;
  t.text_model_dir = scene_->text_model;
  t.method = refer::TrainMethod::kLift;
  t.hold_out_file = dir_->path() / "held.txt";
  refer::RunTrainStage(t);
  EvalOptions o = Options();
  o.workspace = ws;
  const EvalResult r = RunEval(o);
  EXPECT_EQ(r.summary["field"]["queries_scored"].get<size_t>(), 4u);
  const nlohmann::json& u = r.summary["unseen"];
  ASSERT_EQ(u["queries_scored"].get<size_t>(), 1u);
  EXPECT_EQ(u["per_query"][0]["id"], "q001");
  EXPECT_EQ(u["per_query"][0]["source"], "held out");
  EXPECT_NEAR(u["miou_queries"].get<double>(), DirectIou(ws, "the chair left of the table", "chair"), 1e-9);
}

TEST_F(EvalStageTest, PoseCheckNeedsNoFieldAndFindsTheIdentity) {
  EvalOptions o;
  o.workspace = scene_->ws;
  o.reference_poses = scene_->ws / "colmap/undistorted/sparse";
  o.out_dir = dir_->path() / "eval_poses";
  const EvalResult r = RunEval(o);
  const nlohmann::json& p = r.summary["poses"];
  EXPECT_DOUBLE_EQ(p["registered_fraction"].get<double>(), 1.0);
  EXPECT_NEAR(p["scale"].get<double>(), 1.0, 1e-6);
  EXPECT_LT(p["median_rotation_deg"].get<double>(), 1e-3);
  EXPECT_FALSE(r.summary.contains("field"));
  EXPECT_EQ(Lines(o.out_dir / "poses.csv"), 17u);
}

TEST_F(EvalStageTest, BadInputLeavesTheWorkspaceAsItWas) {
  RunEval(Options());
  const std::string manifest = ReadFile(scene_->ws / "workspace.json");
  const std::string summary = ReadFile(scene_->ws / "eval/summary.json");
  auto expect_refused = [&](EvalOptions o, const std::string& part) {
    try {
      RunEval(o);
      ADD_FAILURE() << "expected InputError containing '" << part << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
    EXPECT_EQ(ReadFile(scene_->ws / "workspace.json"), manifest);
    EXPECT_EQ(ReadFile(scene_->ws / "eval/summary.json"), summary);
    EXPECT_TRUE(!fs::exists(scene_->ws / ".staging") || fs::is_empty(scene_->ws / ".staging"));
  };
  EvalOptions o = Options();
  o.ground_truth = dir_->path() / "empty_truth";
  fs::create_directories(o.ground_truth);
  expect_refused(o, "no known layout");
  // A mask of the wrong size.
  const fs::path wrong = dir_->path() / "wrong_size";
  fs::create_directories(wrong / "q000");
  masks::WriteMaskPng(masks::MaskImage(10, 10, 255), wrong / "q000/view_00.png");
  o.ground_truth = wrong;
  expect_refused(o, "10x10");
  o = Options();
  o.ground_truth.clear();
  expect_refused(o, "--ground-truth");
  o = Options();
  o.top_k = 0;
  expect_refused(o, "--top-k");
  // A workspace without a field.
  TempDir bare;
  fs::copy(scene_->ws, bare / "ws", fs::copy_options::recursive);
  fs::remove_all(bare / "ws/field");
  fs::remove_all(bare / "ws/eval");
  o = Options();
  o.workspace = bare / "ws";
  EXPECT_THROW(RunEval(o), InputError);
  EXPECT_FALSE(fs::exists(bare / "ws/eval"));
}

TEST_F(EvalStageTest, TheReportRendersInHeadlessChromium) {
  if (RunCommand("command -v chromium").exit_code != 0) GTEST_SKIP() << "chromium is not installed (scripts/setup.sh installs it)";
  const EvalResult r = RunEval(Options());
  auto dom = [](const fs::path& page) {
    return RunCommand("timeout 120 chromium --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --virtual-time-budget=5000 --dump-dom " +
                      Quote("file://" + fs::absolute(page).string()) + " 2>/dev/null");
  };
  const auto good = dom(r.out_dir / "report.html");
  ASSERT_EQ(good.exit_code, 0) << good.output.substr(0, 500);
  EXPECT_NE(good.output.find("data-images-ok=\"40\""), std::string::npos) << good.output.substr(0, 800);
  EXPECT_NE(good.output.find("data-images-broken=\"0\""), std::string::npos);
  EXPECT_EQ(good.output.find("data-script-error"), std::string::npos);
  // The check can fail: a copy of the report with one picture gone.
  TempDir copy;
  fs::copy(r.out_dir, copy / "eval", fs::copy_options::recursive);
  fs::remove(copy / "eval/report_files/q000/view_00_heat.png");
  const auto bad = dom(copy / "eval/report.html");
  EXPECT_NE(bad.output.find("data-images-broken=\"1\""), std::string::npos) << bad.output.substr(0, 800);
}

TEST_F(EvalStageTest, CommandLineErrorsAreOneLineAndExitTwo) {
  if (BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
  const std::string eval = Quote(BinDir() / "carf_eval");
  auto one_line = [](const std::string& s) { return !s.empty() && s.find('\n') == s.size() - 1; };
  auto r = RunCommand(eval + " -w " + Quote(scene_->ws));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(one_line(r.output)) << r.output;
  r = RunCommand(eval + " -w " + Quote(scene_->ws) + " --ground-truth " + Quote(dir_->path() / "nowhere"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(one_line(r.output)) << r.output;
  r = RunCommand(eval + " -w " + Quote(scene_->ws) + " --views sideways --ground-truth " + Quote(truth_dir()));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  // Success prints the table and the report's path.
  r = RunCommand(eval + " -w " + Quote(scene_->ws) + " --ground-truth " + Quote(truth_dir()) + " --text-model " +
                 Quote(scene_->text_model) + " --out " + Quote(dir_->path() / "eval_cli"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("mIoU over queries (test views)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("report: "), std::string::npos) << r.output;
}

}  // namespace
}  // namespace carf::eval
