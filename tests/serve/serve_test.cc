// carf_serve's endpoints against a server started on a free port over the
// referring-field stage tests' small workspace (trained for a few steps and
// evaluated, so the test views have ground truth): every answer equals a
// direct computation with the predictor, bad requests get their 4xx JSON,
// concurrent requests are answered alike, and nothing is written into the
// workspace. The real browser test is browser_test.py (BrowserTest below).
#include <gtest/gtest.h>

#include <atomic>
#include <map>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "carf/core/error.h"
#include "carf/core/workspace.h"
#include "carf/eval/evaluate.h"
#include "carf/masks/mask_io.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/train_stage.h"
#include "carf/serve/http_server.h"
#include "carf/serve/scene_service.h"
#include "carf/splat/ply_io.h"
#include "gs_train/synthetic_scene.h"
#include "refer/workspace_scene.h"
#include "testing/test_util.h"

// Last: it defines macros that Eigen's headers must not see.
#include <httplib.h>

namespace carf::serve {
namespace {

namespace fs = std::filesystem;
using carf::testing::TempDir;
using nlohmann::json;

// Every file of the workspace with its size and modification time.
std::map<std::string, std::pair<uintmax_t, fs::file_time_type>> Snapshot(const fs::path& dir) {
  std::map<std::string, std::pair<uintmax_t, fs::file_time_type>> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[e.path().string()] = {e.file_size(), e.last_write_time()};
  }
  return files;
}

cv::Mat DecodePng(const std::string& body) {
  return cv::imdecode(std::vector<uchar>(body.begin(), body.end()), cv::IMREAD_UNCHANGED);
}

class ServeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    scene_ = new refer::testing::SceneWorkspace(refer::testing::MakeSceneWorkspace(dir_->path()));
    refer::testing::AddOriginalModelAndTruth(*scene_, dir_->path() / "truth");
    refer::TrainStageOptions o;
    o.workspace = scene_->ws;
    o.text_model_dir = scene_->text_model;
    o.train = refer::TrainOptions::Quick();  // the votes' warm start: a field that selects its objects
    o.train.steps = 60;
    o.checkpoint_every = 0;
    refer::RunTrainStage(o);
    eval::EvalOptions e;
    e.workspace = scene_->ws;
    e.ground_truth = dir_->path() / "truth";
    e.text_model_dir = scene_->text_model;
    e.max_pairs = 0;
    eval::RunEval(e);
    before_ = new std::map<std::string, std::pair<uintmax_t, fs::file_time_type>>(Snapshot(scene_->ws));
    service_ = SceneService::Load(scene_->ws, scene_->text_model).release();
    server_ = new HttpServer(*service_);
    port_ = server_->Start("127.0.0.1", 0);
  }
  static void TearDownTestSuite() {
    delete server_;
    delete service_;
    delete before_;
    delete scene_;
    delete dir_;
  }
  static httplib::Client Client() {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(60, 0);
    return c;
  }
  static std::unique_ptr<refer::FieldPredictor> Predictor() {
    const Workspace ws = Workspace::Open(scene_->ws, Workspace::Mode::kReadOnly);
    return refer::FieldPredictor::Load(ws, scene_->text_model);
  }
  // Status and error message of a request that must fail with a JSON error.
  static std::pair<int, std::string> Refused(const httplib::Result& r) {
    if (!r) return {0, "no answer"};
    const json body = json::parse(r->body, nullptr, false);
    EXPECT_TRUE(body.is_object() && body.contains("error")) << r->status << ": " << r->body.substr(0, 200);
    return {r->status, body.is_object() ? body.value("error", "") : ""};
  }
  static TempDir* dir_;
  static refer::testing::SceneWorkspace* scene_;
  static std::map<std::string, std::pair<uintmax_t, fs::file_time_type>>* before_;
  static SceneService* service_;
  static HttpServer* server_;
  static int port_;
};

TempDir* ServeTest::dir_ = nullptr;
refer::testing::SceneWorkspace* ServeTest::scene_ = nullptr;
std::map<std::string, std::pair<uintmax_t, fs::file_time_type>>* ServeTest::before_ = nullptr;
SceneService* ServeTest::service_ = nullptr;
HttpServer* ServeTest::server_ = nullptr;
int ServeTest::port_ = 0;

TEST_F(ServeTest, ThePageAndTheViewsAreServed) {
  auto c = Client();
  const auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("/api/query"), std::string::npos);
  const auto r = c.Get("/api/views");
  ASSERT_TRUE(r);
  const json views = json::parse(r->body)["views"];
  ASSERT_EQ(views.size(), 16u);
  size_t test = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    EXPECT_EQ(views[i]["name"], scene_->view_names[i]);
    EXPECT_EQ(views[i]["width"], 64);
    test += views[i]["split"] == "test";
    EXPECT_EQ(views[i]["truth"].get<bool>(), views[i]["split"] == "test");  // the workspace was evaluated
  }
  EXPECT_EQ(test, 2u);
}

// A phrase never trained on: per view the area and maximum of its logits
// rendered at a quarter of each side, as the predictor renders them.
TEST_F(ServeTest, AQueryAnswersEveryViewAsThePredictorRendersIt) {
  auto c = Client();
  const std::string text = "a red seat on the left";
  const auto r = c.Get("/api/query?" + httplib::detail::params_to_query_str({{"text", text}}));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json a = json::parse(r->body);
  EXPECT_EQ(a["text"], text);
  EXPECT_EQ(a["trained_id"], "");
  ASSERT_EQ(a["views"].size(), 16u);
  auto p = Predictor();
  std::vector<splat::RasterCamera> cams = scene_->cameras;
  const std::vector<std::vector<float>> logits = p->Logits(text, cams);
  EXPECT_EQ(a["selected"].get<size_t>(), p->Selection(text).size());
  for (size_t v = 0; v < cams.size(); ++v) {
    splat::RasterCamera small = cams[v];
    small.width = 16;
    small.height = 12;
    small.fx /= 4;
    small.fy /= 4;
    small.cx /= 4;
    small.cy /= 4;
    const refer::LogitImage image = p->Render(logits[v], small);
    EXPECT_NEAR(a["views"][v]["area"].get<double>(), masks::MaskAreaFraction(image.Mask()), 2.0 / (16 * 12)) << v;
    EXPECT_NEAR(a["views"][v]["max_logit"].get<double>(), *std::max_element(image.logit.begin(), image.logit.end()), 1e-4) << v;
  }
  // The same phrase by POST form: the cached answer, the same numbers.
  const auto b = c.Post("/api/query", httplib::Params{{"text", text}});
  ASSERT_TRUE(b);
  ASSERT_EQ(b->status, 200);
  const json ab = json::parse(b->body);
  EXPECT_TRUE(ab["cached"].get<bool>());
  EXPECT_EQ(ab["views"], a["views"]);
  // A trained query names its id.
  const auto t = c.Get("/api/query?text=the%20wooden%20table");
  ASSERT_TRUE(t);
  EXPECT_EQ(json::parse(t->body)["trained_id"], "q002");
}

TEST_F(ServeTest, ViewImagesAreThePredictorsPictures) {
  auto c = Client();
  auto p = Predictor();
  const std::string text = "the small lamp";
  const auto mask = c.Get("/api/view.png?view=view_03&kind=mask&text=the%20small%20lamp");
  ASSERT_TRUE(mask);
  ASSERT_EQ(mask->status, 200) << mask->body;
  EXPECT_EQ(mask->get_header_value("Content-Type"), "image/png");
  const cv::Mat m = DecodePng(mask->body);
  ASSERT_EQ(m.cols, 64);
  ASSERT_EQ(m.rows, 48);
  const masks::MaskImage want = p->Render(p->Logits(text, {scene_->cameras[3]}).front(), scene_->cameras[3]).Mask();
  size_t same = 0;
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) same += m.at<uint8_t>(y, x) == want.at(x, y);
  }
  EXPECT_EQ(same, 64u * 48u);
  for (const char* kind : {"overlay", "heat", "photo", "truth"}) {
    const auto r = c.Get(std::string("/api/view.png?view=0&text=the%20small%20lamp&kind=") + kind);
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << kind << ": " << r->body;
    const cv::Mat img = DecodePng(r->body);
    EXPECT_EQ(img.cols, 64) << kind;
    EXPECT_EQ(img.channels(), 3) << kind;
  }
  const auto thumb = c.Get("/api/view.png?view=1&kind=photo&divisor=4");
  ASSERT_TRUE(thumb);
  EXPECT_EQ(DecodePng(thumb->body).cols, 16);
  // A strip thumbnail's mask (through the captured weights) is the rasterizer's at that size.
  const auto small = c.Get("/api/view.png?view=3&kind=mask&divisor=4&text=the%20small%20lamp");
  ASSERT_TRUE(small);
  const cv::Mat sm = DecodePng(small->body);
  ASSERT_EQ(sm.cols, 16);
  splat::RasterCamera cam = scene_->cameras[3];
  cam.width = 16;
  cam.height = 12;
  for (double* k : {&cam.fx, &cam.fy, &cam.cx, &cam.cy}) *k /= 4;
  const masks::MaskImage want_small = p->Render(p->Logits(text, {cam}).front(), cam).Mask();
  int differ = 0, inside = 0;
  for (int y = 0; y < 12; ++y) {
    for (int x = 0; x < 16; ++x) {
      differ += (sm.at<uint8_t>(y, x) != 0) != (want_small.at(x, y) != 0);
      inside += want_small.at(x, y) != 0;
    }
  }
  EXPECT_LE(differ, 2);  // float rounding at logit 0 may flip a pixel
  EXPECT_GT(inside, 0);
  // Ground truth exists for test views only.
  const auto [status, error] = Refused(c.Get("/api/view.png?view=1&kind=truth&text=the%20small%20lamp"));
  EXPECT_EQ(status, 400);
  EXPECT_NE(error.find("no ground truth"), std::string::npos) << error;
}

TEST_F(ServeTest, TheOrbitRendersTheSceneWithTheSelectionTinted) {
  auto c = Client();
  auto get = [&](const std::string& query) {
    const auto r = c.Get("/api/render?" + query);
    EXPECT_TRUE(r && r->status == 200) << (r ? r->body : "no answer");
    return r ? DecodePng(r->body) : cv::Mat();
  };
  const cv::Mat plain = get("az=0&el=20&zoom=1&w=96&h=72");
  ASSERT_EQ(plain.cols, 96);
  ASSERT_EQ(plain.rows, 72);
  EXPECT_GT(cv::sum(plain)[0] + cv::sum(plain)[1] + cv::sum(plain)[2], 1000.0);  // the scene is in view
  const cv::Mat tinted = get("az=0&el=20&zoom=1&w=96&h=72&text=the%20wooden%20table");
  const cv::Mat turned = get("az=90&el=20&zoom=1&w=96&h=72");
  EXPECT_GT(cv::norm(plain, tinted, cv::NORM_L1), 100.0);
  EXPECT_GT(cv::norm(plain, turned, cv::NORM_L1), 100.0);
  // Red rises where the selection is: the tint only moves pixels towards red.
  EXPECT_GT(cv::sum(tinted)[2], cv::sum(plain)[2]);
}

TEST_F(ServeTest, ThePlyIsTheSelection) {
  auto c = Client();
  const auto r = c.Get("/api/ply?text=the%20red%20chair");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  std::istringstream in(r->body);
  const splat::GaussianSet g = splat::ReadGaussiansPly(in, "answer");
  EXPECT_EQ(g.size(), Predictor()->Selection("the red chair").size());
  EXPECT_GT(g.size(), 0u);
}

TEST_F(ServeTest, BadRequestsGetTheirFourHundredsAsJson) {
  auto c = Client();
  const std::string big(100 * 1024, 'a');
  const std::vector<std::pair<std::string, int>> gets = {
      {"/api/view.png?view=99&kind=photo", 400},
      {"/api/view.png?view=..%2F..%2Fetc%2Fpasswd&kind=photo", 400},
      {"/api/view.png?kind=photo", 400},
      {"/api/view.png?view=0&kind=secret&text=a", 400},
      {"/api/query?text=", 400},
      {"/api/query?text=%20%20", 400},
      {"/api/query", 400},
      {"/api/render?az=north", 400},
      {"/api/render?w=5000", 400},
      {"/api/render?zoom=0", 400},
      {"/api/ply", 400},
      {"/api/nothing", 404},
  };
  for (const auto& [path, want] : gets) {
    const auto [status, error] = Refused(c.Get(path));
    EXPECT_EQ(status, want) << path << ": " << error;
    EXPECT_FALSE(error.empty()) << path;
  }
  // Text over the limit, by POST (the body) and by GET (the URL).
  EXPECT_EQ(Refused(c.Post("/api/query", httplib::Params{{"text", std::string(600, 'a')}})).first, 413);
  const auto huge = c.Post("/api/query", httplib::Params{{"text", big}});
  ASSERT_TRUE(huge);
  EXPECT_EQ(huge->status, 413);
  const auto long_get = c.Get("/api/query?text=" + big);
  ASSERT_TRUE(long_get);
  EXPECT_GE(long_get->status, 400);
  EXPECT_LT(long_get->status, 500);
  // Garbage JSON is no form: no text.
  const auto garbage = Refused(c.Post("/api/query", "{\"text\": [garbage", "application/json"));
  EXPECT_EQ(garbage.first, 400);
  // And the server still answers.
  const auto ok = c.Get("/api/views");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
}

TEST_F(ServeTest, ConcurrentRequestsAreAnsweredAsSequentialOnes) {
  const std::vector<std::string> texts = {"the red chair", "the wooden table", "the small lamp", "a lamp", "a chair"};
  std::map<std::string, json> sequential;
  for (const std::string& t : texts) {
    auto c = Client();
    sequential[t] = json::parse(c.Get("/api/query?" + httplib::detail::params_to_query_str({{"text", t}}))->body)["views"];
  }
  std::atomic<int> good{0};
  std::vector<std::thread> threads;
  for (int k = 0; k < 10; ++k) {
    threads.emplace_back([&, k] {
      auto c = Client();
      const std::string& t = texts[static_cast<size_t>(k) % texts.size()];
      const auto r = c.Get("/api/query?" + httplib::detail::params_to_query_str({{"text", t}}));
      if (r && r->status == 200 && json::parse(r->body)["views"] == sequential[t]) ++good;
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(good.load(), 10);
}

TEST_F(ServeTest, TooManyRequestsAreRefusedAndTheWorkspaceIsNeverWritten) {
  ServeLimits tight;
  tight.requests_per_second = 3;
  HttpServer limited(*service_, tight);
  const int port = limited.Start("127.0.0.1", 0);
  httplib::Client c("127.0.0.1", port);
  int refused = 0;
  for (int i = 0; i < 10; ++i) {
    const auto r = c.Get("/api/views");
    ASSERT_TRUE(r);
    refused += r->status == 429;
  }
  EXPECT_GE(refused, 5);
  limited.Stop();
  EXPECT_EQ(Snapshot(scene_->ws), *before_);
}

// The page in headless Chromium (browser_test.py): a phrase never trained on
// typed into the page, its mask loaded and different from the photo, one
// drag of the free camera changing the frame, a screenshot.
TEST_F(ServeTest, ABrowserTypesAPhraseSeesItsMaskAndOrbits) {
  if (carf::testing::BinDir().empty() || carf::testing::SourceDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR / CARF_SOURCE_DIR not set";
  const std::string python = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  const fs::path shot = dir_->path() / "page.png";
  const auto r = carf::testing::RunCommand(
      "timeout 300 " + python + " " + carf::testing::Quote(carf::testing::SourceDir() / "tests/serve/browser_test.py") +
      " --serve " + carf::testing::Quote(carf::testing::BinDir() / "carf_serve") + " --workspace " +
      carf::testing::Quote(scene_->ws) + " --text-model " + carf::testing::Quote(scene_->text_model) +
      " --phrase 'a red chair' --screenshot " + carf::testing::Quote(shot) + " 2>&1");
  if (r.exit_code == 77) GTEST_SKIP() << r.output;
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("browser_test: passed"), std::string::npos) << r.output;
  EXPECT_GT(fs::file_size(shot), 10000u);
}


// The orbit's centre is the point every camera looks at, its radius their
// distance, azimuth 0 / elevation of the cameras puts the eye on the first
// camera, and every pose looks at the centre with the image's up along up.
TEST(OrbitRigTest, CamerasOnACircleGiveTheirCentreRadiusAndPoses) {
  const Eigen::Vector3d target(0.5, -0.2, 1.0);
  std::vector<splat::RasterCamera> cams;
  for (int k = 0; k < 8; ++k) {
    const double a = 2 * M_PI * k / 8;
    // COLMAP convention, world up = -y (as the stage tests' scene): eyes on a circle 3 away, 1 above.
    const Eigen::Vector3d eye = target + Eigen::Vector3d(3 * std::cos(a), -1.0, 3 * std::sin(a));
    cams.push_back(gs_train::testing::LookAtCamera(eye - target, 64, 48, 50));
    // LookAtCamera looks at the origin: shift the world so that it looks at `target`.
    splat::RasterCamera& c = cams.back();
    Eigen::Matrix3d r;
    for (int i = 0; i < 9; ++i) r(i / 3, i % 3) = c.cam_from_world_rotation[static_cast<size_t>(i)];
    const Eigen::Vector3d t = Eigen::Vector3d(c.cam_from_world_translation[0], c.cam_from_world_translation[1],
                                              c.cam_from_world_translation[2]) - r * target;
    for (int i = 0; i < 3; ++i) c.cam_from_world_translation[static_cast<size_t>(i)] = t(i);
  }
  const OrbitRig rig(cams);
  EXPECT_LT((rig.centre() - target).norm(), 1e-6);
  EXPECT_NEAR(rig.radius(), std::sqrt(10.0), 1e-6);
  const double elevation = std::asin(1.0 / std::sqrt(10.0)) * 180 / M_PI * (rig.up().y() < 0 ? 1 : -1);
  const splat::RasterCamera c = rig.Camera({0, elevation, 1}, 64, 48);
  Eigen::Matrix3d r;
  for (int i = 0; i < 9; ++i) r(i / 3, i % 3) = c.cam_from_world_rotation[static_cast<size_t>(i)];
  const Eigen::Vector3d t(c.cam_from_world_translation[0], c.cam_from_world_translation[1], c.cam_from_world_translation[2]);
  const Eigen::Vector3d eye = -r.transpose() * t;
  EXPECT_LT((eye - (target + Eigen::Vector3d(3, -1, 0))).norm(), 1e-6);  // the first camera's place
  EXPECT_LT(((r * target + t).normalized() - Eigen::Vector3d::UnitZ()).norm(), 1e-9);  // the centre straight ahead
  EXPECT_LT(r.row(1).dot(rig.up()), 0.0);  // image down is against up
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_THROW(OrbitRig({}), InputError);
}

// The executable: bad flags and a workspace without a field are one line and exit 2.
TEST(CarfServeCli, BadInputIsOneLineAndExitTwo) {
  if (carf::testing::BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
  TempDir dir;
  fs::create_directories(dir / "empty");
  for (const std::string& flags : {std::string("--workspace ") + carf::testing::Quote(dir / "missing"),
                                   std::string("--workspace ") + carf::testing::Quote(dir / "empty"),
                                   std::string("--workspace x --port 70000"), std::string("--workspace x --device tpu"),
                                   std::string("--no-such-flag")}) {
    const auto r = carf::testing::RunCommand(carf::testing::Quote(carf::testing::BinDir() / "carf_serve") + " " + flags + " 2>&1");
    EXPECT_EQ(r.exit_code, 2) << flags << ": " << r.output;
    std::string msg = r.output;
    while (!msg.empty() && msg.back() == '\n') msg.pop_back();
    EXPECT_FALSE(msg.empty()) << flags;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << flags << ": " << r.output;
  }
}

}  // namespace
}  // namespace carf::serve
