// carf_render: renders a 3DGS PLY (Inria layout) for the workspace's
// undistorted cameras, or for one camera given on the command line, and writes
// PNG images (optionally depth and alpha) to a folder.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <sstream>

#include <Eigen/Geometry>

#include "carf/core/app.h"
#include "carf/splat/device_raster.h"
#include "carf/core/error.h"
#include "carf/splat/ply_io.h"
#include "render_views.h"

namespace {

std::vector<double> ParseNumbers(const std::string& s, size_t expected, const char* flag) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      carf::ThrowInput("{}: '{}' is not a number", flag, item);
    }
  }
  if (v.size() != expected) carf::ThrowInput("{} needs {} comma-separated numbers, got {}", flag, expected, v.size());
  return v;
}

std::vector<std::string> ParseNames(const std::string& s) {
  std::vector<std::string> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) v.push_back(item);
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_render", [&]() -> int {
    CLI::App app{"Render a Gaussian splat PLY for a workspace's cameras or a given camera", "carf_render"};
    std::string ply, workspace, views, out_dir, camera_flag, pose_flag, background = "0,0,0", device = "auto";
    carf::render::RenderViewsOptions options;
    carf::CommonFlags common;
    app.add_option("--ply", ply, "Gaussians in the Inria 3DGS PLY layout")->required();
    app.add_option("--workspace,-w", workspace, "CaRF workspace whose undistorted cameras to render");
    app.add_option("--views", views, "Comma-separated image names to render (default: all)");
    app.add_option("--out", out_dir, "Output folder (default: <workspace>/renders)");
    app.add_option("--camera", camera_flag, "Render one PINHOLE camera instead: W,H,fx,fy,cx,cy");
    app.add_option("--pose", pose_flag, "cam_from_world of --camera: qw,qx,qy,qz,tx,ty,tz (default: identity)");
    app.add_option("--background", background, "Background RGB in [0,1]")->capture_default_str();
    app.add_option("--device", device, "auto | cpu | cuda")->capture_default_str();
    app.add_flag("--depth", options.write_depth, "Also write <name>.depth.png (16-bit, mean depth in mm)");
    app.add_flag("--alpha", options.write_alpha, "Also write <name>.alpha.png (8-bit accumulated alpha)");
    common.Add(app);
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    common.Apply();
    options.device = carf::splat::ResolveRasterDevice(device);
    options.background = ParseNumbers(background, 3, "--background");
    if (camera_flag.empty() && workspace.empty()) throw carf::InputError("give --workspace DIR or --camera W,H,fx,fy,cx,cy");
    if (!pose_flag.empty() && camera_flag.empty()) throw carf::InputError("--pose needs --camera");
    if (!camera_flag.empty() && !views.empty()) throw carf::InputError("--views and --camera exclude each other");
    if (out_dir.empty()) {
      if (workspace.empty()) throw carf::InputError("--out is required with --camera and no --workspace");
      out_dir = (std::filesystem::path(workspace) / "renders").string();
    }
    options.out_dir = out_dir;

    carf::splat::NamedCameras cameras;
    if (!camera_flag.empty()) {
      const std::vector<double> c = ParseNumbers(camera_flag, 6, "--camera");
      carf::splat::RasterCamera cam;
      cam.width = static_cast<int>(c[0]);
      cam.height = static_cast<int>(c[1]);
      if (cam.width != c[0] || cam.height != c[1]) throw carf::InputError("--camera: width and height must be integers");
      cam.fx = c[2];
      cam.fy = c[3];
      cam.cx = c[4];
      cam.cy = c[5];
      if (!pose_flag.empty()) {
        const std::vector<double> p = ParseNumbers(pose_flag, 7, "--pose");
        Eigen::Quaterniond q(p[0], p[1], p[2], p[3]);
        if (q.norm() < 1e-12) throw carf::InputError("--pose: the quaternion is zero");
        const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) cam.cam_from_world_rotation[i * 3 + j] = R(i, j);
        cam.cam_from_world_translation = {p[4], p[5], p[6]};
      }
      cam.Check();
      cameras.emplace_back("render", cam);
    } else {
      cameras = carf::splat::WorkspaceCameras(workspace, ParseNames(views));
    }
    const carf::splat::GaussianSet gaussians = carf::splat::ReadGaussiansPly(std::filesystem::path(ply));
    const int n = carf::render::RenderViews(gaussians, cameras, options);
    fmt::print("rendered {} view{} of {} Gaussians to {}\n", n, n == 1 ? "" : "s", gaussians.size(), out_dir);
    return 0;
  });
}
