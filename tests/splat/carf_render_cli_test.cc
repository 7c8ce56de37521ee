// End-to-end tests of carf_render: a workspace with an undistorted model and a
// PLY in another trainer's property order, rendered through the executable.
#include <gtest/gtest.h>

#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/splat/ply_io.h"
#include "carf/splat/rasterizer.h"
#include "test_scenes.h"
#include "testing/test_util.h"

namespace carf::splat {
namespace {

namespace fs = std::filesystem;
using carf::testing::RunCommand;
using carf::testing::TempDir;

std::string Bin() { return (carf::testing::BinDir() / "carf_render").string(); }

// A workspace with two PINHOLE views looking at the scene of TestCamera.
colmap::Reconstruction MakeWorkspace(const fs::path& ws) {
  colmap::Reconstruction rec;
  rec.cameras[1] = colmap::Camera::Pinhole(1, 80, 60, 70, 72, 40.5, 29.5);
  for (int i = 0; i < 2; ++i) {
    colmap::Image im;
    im.image_id = i + 1;
    im.camera_id = 1;
    im.name = i == 0 ? "view_a.jpg" : "sub/view_b.jpg";
    im.cam_from_world_rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitY()));
    im.cam_from_world_translation = Eigen::Vector3d(0.1 * i, 0, 0);
    rec.images[im.image_id] = im;
  }
  colmap::WriteReconstruction(rec, ws / "colmap" / "undistorted" / "sparse", colmap::ModelFormat::kBinary);
  return rec;
}

// Writes `g` (degree 1) the way some other trainers do: no normals, the
// opacity first, rotations before scales.
void WriteForeignPly(const GaussianSet& g, const fs::path& path) {
  std::ofstream out(path, std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << g.size() << "\n";
  std::vector<std::string> props = {"opacity", "x", "y", "z", "rot_0", "rot_1", "rot_2", "rot_3",
                                    "scale_0", "scale_1", "scale_2", "f_dc_0", "f_dc_1", "f_dc_2"};
  for (int i = 0; i < 9; ++i) props.push_back("f_rest_" + std::to_string(i));
  for (const auto& p : props) out << "property float " << p << "\n";
  out << "end_header\n";
  for (size_t i = 0; i < g.size(); ++i) {
    std::vector<float> row = {g.logit_opacities[i]};
    for (int a = 0; a < 3; ++a) row.push_back(g.means[i * 3 + a]);
    for (int a = 0; a < 4; ++a) row.push_back(g.rotations[i * 4 + a]);
    for (int a = 0; a < 3; ++a) row.push_back(g.log_scales[i * 3 + a]);
    for (int c = 0; c < 3; ++c) row.push_back(g.sh[i * 12 + c]);
    for (int c = 0; c < 3; ++c)
      for (int k = 1; k < 4; ++k) row.push_back(g.sh[(i * 4 + k) * 3 + c]);
    out.write(reinterpret_cast<const char*>(row.data()), row.size() * 4);
  }
}

TEST(CarfRenderCli, RendersAForeignPlyForEveryWorkspaceView) {
  TempDir tmp;
  const colmap::Reconstruction rec = MakeWorkspace(tmp / "ws");
  testing::SceneOptions o;
  o.num = 300;
  o.sh_degree = 1;
  const RasterCamera cam0 = RasterCameraFromColmap(rec.cameras.at(1), rec.images.at(1));
  const GaussianSet g = testing::RandomScene(cam0, o, 3);
  WriteForeignPly(g, tmp / "scene.ply");
  const auto r = RunCommand(Bin() + " --ply " + (tmp / "scene.ply").string() + " --workspace " + (tmp / "ws").string() +
                            " --depth --alpha --background 0,0,1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* name : {"view_a", "sub/view_b"}) {
    for (const char* suffix : {".png", ".alpha.png", ".depth.png"})
      EXPECT_TRUE(fs::exists(tmp / "ws" / "renders" / (std::string(name) + suffix))) << name << suffix;
  }
  // The PNG is the library's render, rounded to 8 bits.
  const cv::Mat png = cv::imread((tmp / "ws" / "renders" / "view_a.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(png.cols, 80);
  ASSERT_EQ(png.rows, 60);
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterOptions opt;
  opt.background = {0, 0, 1};
  RasterizeForward(ShInputs(g), cam0, opt, &ctx, &out);
  int worst = 0;
  double sum = 0;
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x)
      for (int c = 0; c < 3; ++c) {
        const float v = std::clamp(out.image[c * 4800 + y * 80 + x], 0.0f, 1.0f);
        worst = std::max(worst, std::abs(int(png.at<cv::Vec3b>(y, x)[2 - c]) - int(std::lround(v * 255))));
        sum += v;
      }
  EXPECT_EQ(worst, 0);
  EXPECT_GT(sum, 100.0);  // not an empty image
  const cv::Mat depth = cv::imread((tmp / "ws" / "renders" / "view_a.depth.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16UC1);
  const size_t center = 30 * 80 + 40;
  ASSERT_GT(out.alpha[center], 1e-3f);
  EXPECT_NEAR(depth.at<uint16_t>(30, 40), 1000.0 * out.depth[center] / out.alpha[center], 1.0);
}

TEST(CarfRenderCli, SelectedViewsAndCommandLineCamera) {
  TempDir tmp;
  MakeWorkspace(tmp / "ws");
  testing::SceneOptions o;
  o.num = 50;
  WriteGaussiansPly(testing::RandomScene(testing::TestCamera(80, 60), o, 4), tmp / "g.ply");
  auto r = RunCommand(Bin() + " --ply " + (tmp / "g.ply").string() + " -w " + (tmp / "ws").string() +
                      " --views sub/view_b.jpg --out " + (tmp / "out").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(tmp / "out" / "sub" / "view_b.png"));
  EXPECT_FALSE(fs::exists(tmp / "out" / "view_a.png"));
  r = RunCommand(Bin() + " --ply " + (tmp / "g.ply").string() + " --camera 64,48,50,50,32,24 --pose 1,0,0,0,0,0,0 --out " +
                 (tmp / "cam").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const cv::Mat png = cv::imread((tmp / "cam" / "render.png").string());
  EXPECT_EQ(png.cols, 64);
  EXPECT_EQ(png.rows, 48);
}

TEST(CarfRenderCli, BadInputsExitWithCode2) {
  TempDir tmp;
  MakeWorkspace(tmp / "ws");
  testing::SceneOptions o;
  o.num = 5;
  WriteGaussiansPly(testing::RandomScene(testing::TestCamera(80, 60), o, 5), tmp / "g.ply");
  std::ofstream(tmp / "broken.ply") << "ply\nformat ascii 1.0\nend_header\n";
  const std::string ws = " -w " + (tmp / "ws").string();
  const std::string ply = " --ply " + (tmp / "g.ply").string();
  for (const std::string& args :
       {ply + ws + " --views nope.jpg", " --ply " + (tmp / "missing.ply").string() + ws,
        " --ply " + (tmp / "broken.ply").string() + ws, ply + " -w " + (tmp / "empty").string(),
        ply + " --camera 64,48,50 --out " + (tmp / "x").string(), ply, ply + ws + " --background 1,2"}) {
    const auto r = RunCommand(Bin() + args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_FALSE(r.output.empty());
  }
}

}  // namespace
}  // namespace carf::splat
