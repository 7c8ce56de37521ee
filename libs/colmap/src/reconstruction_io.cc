// COLMAP's text model files (.txt) and the folder functions; the binary
// files are in reconstruction_io_binary.cc.
#include "carf/colmap/reconstruction_io.h"

#include <algorithm>
#include <fstream>
#include <istream>
#include <limits>
#include <ostream>
#include <sstream>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::colmap {
namespace {

// ------------------------------------------------------------------ text ---
bool NextDataLine(std::istream& in, std::string* line) {
  while (std::getline(in, *line)) {
    const auto first = line->find_first_not_of(" \t\r");
    if (first == std::string::npos || (*line)[first] == '#') continue;
    return true;
  }
  return false;
}

template <typename T>
T Parse(std::istringstream& ss, const char* what, const std::string& line) {
  T v{};
  if (!(ss >> v)) ThrowInput("malformed line (bad {}): '{}'", what, line.substr(0, 120));
  return v;
}

std::ostream& Precise(std::ostream& out) {
  out.precision(17);
  return out;
}

}  // namespace

// -------------------------------------------------------------- text I/O ---
std::map<camera_t, Camera> ReadCamerasText(std::istream& in) {
  std::map<camera_t, Camera> cameras;
  std::string line;
  while (NextDataLine(in, &line)) {
    std::istringstream ss(line);
    Camera c;
    c.camera_id = Parse<camera_t>(ss, "camera id", line);
    c.model_id = CameraModelIdFromName(Parse<std::string>(ss, "camera model", line));
    c.width = Parse<uint64_t>(ss, "width", line);
    c.height = Parse<uint64_t>(ss, "height", line);
    double p = 0;
    while (ss >> p) c.params.push_back(p);
    if (!ss.eof()) ThrowInput("malformed line (bad parameter): '{}'", line.substr(0, 120));
    if (static_cast<int>(c.params.size()) != CameraModelNumParams(c.model_id)) {
      ThrowInput("camera {} ({}) has {} parameters, expected {}", c.camera_id, c.ModelName(),
                 c.params.size(), CameraModelNumParams(c.model_id));
    }
    if (!cameras.emplace(c.camera_id, c).second) ThrowInput("duplicate camera id {}", c.camera_id);
  }
  return cameras;
}

std::map<image_t, Image> ReadImagesText(std::istream& in) {
  std::map<image_t, Image> images;
  std::string line;
  while (NextDataLine(in, &line)) {
    std::istringstream ss(line);
    Image im;
    im.image_id = Parse<image_t>(ss, "image id", line);
    double q[4], t[3];
    for (double& v : q) v = Parse<double>(ss, "quaternion", line);
    for (double& v : t) v = Parse<double>(ss, "translation", line);
    im.cam_from_world_rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    im.cam_from_world_translation = Eigen::Vector3d(t[0], t[1], t[2]);
    im.camera_id = Parse<camera_t>(ss, "camera id", line);
    // The name is the rest of the line (COLMAP names never hold newlines).
    std::string name;
    std::getline(ss >> std::ws, name);
    while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
    if (name.empty()) ThrowInput("malformed line (missing image name): '{}'", line.substr(0, 120));
    im.name = name;
    // The second line lists the 2D points and may be empty.
    std::string points_line;
    if (!std::getline(in, points_line)) ThrowInput("image {} has no points line (truncated file?)", im.image_id);
    std::istringstream ps(points_line);
    double x = 0, y = 0;
    long long pid = 0;
    while (ps >> x) {
      if (!(ps >> y >> pid)) ThrowInput("malformed points line of image {}", im.image_id);
      Point2D p;
      p.xy = {x, y};
      p.point3D_id = pid < 0 ? kInvalidPoint3DId : static_cast<point3D_t>(pid);
      im.points2D.push_back(p);
    }
    if (!ps.eof()) ThrowInput("malformed points line of image {}", im.image_id);
    if (!images.emplace(im.image_id, std::move(im)).second) ThrowInput("duplicate image id");
  }
  return images;
}

std::map<point3D_t, Point3D> ReadPoints3DText(std::istream& in) {
  std::map<point3D_t, Point3D> points;
  std::string line;
  while (NextDataLine(in, &line)) {
    std::istringstream ss(line);
    const auto id = Parse<point3D_t>(ss, "point id", line);
    Point3D p;
    for (int k = 0; k < 3; ++k) p.xyz[k] = Parse<double>(ss, "coordinate", line);
    for (int k = 0; k < 3; ++k) {
      const int c = Parse<int>(ss, "colour", line);
      if (c < 0 || c > 255) ThrowInput("malformed line (colour out of range): '{}'", line.substr(0, 120));
      p.rgb[k] = static_cast<uint8_t>(c);
    }
    p.error = Parse<double>(ss, "error", line);
    uint32_t image_id = 0, idx = 0;
    while (ss >> image_id) {
      if (!(ss >> idx)) ThrowInput("malformed track of 3D point {}", id);
      p.track.push_back({image_id, idx});
    }
    if (!ss.eof()) ThrowInput("malformed track of 3D point {}", id);
    if (!points.emplace(id, std::move(p)).second) ThrowInput("duplicate 3D point id {}", id);
  }
  return points;
}

void WriteCamerasText(const std::map<camera_t, Camera>& cameras, std::ostream& out) {
  Precise(out);
  out << "# Camera list with one line of data per camera:\n"
      << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
      << "# Number of cameras: " << cameras.size() << "\n";
  for (const auto& [id, c] : cameras) {
    out << id << " " << c.ModelName() << " " << c.width << " " << c.height;
    for (double p : c.params) out << " " << p;
    out << "\n";
  }
}

void WriteImagesText(const std::map<image_t, Image>& images, std::ostream& out) {
  Precise(out);
  size_t num_obs = 0;
  for (const auto& [id, im] : images) num_obs += im.NumPoints3D();
  const double mean_obs = images.empty() ? 0.0 : static_cast<double>(num_obs) / images.size();
  out << "# Image list with two lines of data per image:\n"
      << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
      << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
      << "# Number of images: " << images.size() << ", mean observations per image: " << mean_obs << "\n";
  for (const auto& [id, im] : images) {
    const auto& q = im.cam_from_world_rotation;
    const auto& t = im.cam_from_world_translation;
    out << id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " " << t.x() << " "
        << t.y() << " " << t.z() << " " << im.camera_id << " " << im.name << "\n";
    bool first = true;
    for (const auto& p : im.points2D) {
      if (!first) out << " ";
      first = false;
      out << p.xy.x() << " " << p.xy.y() << " ";
      if (p.HasPoint3D()) {
        out << p.point3D_id;
      } else {
        out << -1;
      }
    }
    out << "\n";
  }
}

void WritePoints3DText(const std::map<point3D_t, Point3D>& points, std::ostream& out) {
  Precise(out);
  size_t track_sum = 0;
  for (const auto& [id, p] : points) track_sum += p.track.size();
  const double mean_track = points.empty() ? 0.0 : static_cast<double>(track_sum) / points.size();
  out << "# 3D point list with one line of data per point:\n"
      << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
      << "# Number of points: " << points.size() << ", mean track length: " << mean_track << "\n";
  for (const auto& [id, p] : points) {
    out << id << " " << p.xyz.x() << " " << p.xyz.y() << " " << p.xyz.z() << " " << int(p.rgb[0]) << " "
        << int(p.rgb[1]) << " " << int(p.rgb[2]) << " " << p.error;
    for (const auto& el : p.track) out << " " << el.image_id << " " << el.point2D_idx;
    out << "\n";
  }
}

// ----------------------------------------------------------------- folders ---
namespace {
const char* kFiles[3] = {"cameras", "images", "points3D"};

template <typename Fn>
auto ReadOne(const fs::path& path, bool binary, Fn&& fn) {
  std::ifstream in(path, binary ? std::ios::binary : std::ios::in);
  if (!in) ThrowInput("cannot read {}", path.string());
  try {
    return fn(in);
  } catch (const InputError& e) {
    ThrowInput("{}: {}", path.string(), e.what());
  }
}
}  // namespace

std::map<camera_t, Camera> ReadCamerasFile(const fs::path& path) {
  const bool bin = path.extension() == ".bin";
  return ReadOne(path, bin, [&](std::istream& in) { return bin ? ReadCamerasBinary(in) : ReadCamerasText(in); });
}

std::map<image_t, Image> ReadImagesFile(const fs::path& path) {
  const bool bin = path.extension() == ".bin";
  return ReadOne(path, bin, [&](std::istream& in) { return bin ? ReadImagesBinary(in) : ReadImagesText(in); });
}

bool IsModelDirectory(const fs::path& dir) {
  for (const char* ext : {".bin", ".txt"}) {
    bool all = true;
    for (const char* f : kFiles) all = all && fs::is_regular_file(dir / (std::string(f) + ext));
    if (all) return true;
  }
  return false;
}

ModelFormat DetectModelFormat(const fs::path& dir) {
  if (!fs::is_directory(dir)) ThrowInput("model folder {} does not exist", dir.string());
  std::string missing;
  for (const auto& [ext, fmt] : {std::pair{".bin", ModelFormat::kBinary}, std::pair{".txt", ModelFormat::kText}}) {
    bool all = true;
    for (const char* f : kFiles) all = all && fs::is_regular_file(dir / (std::string(f) + ext));
    if (all) return fmt;
  }
  for (const char* f : kFiles) {
    if (!fs::exists(dir / (std::string(f) + ".bin")) && !fs::exists(dir / (std::string(f) + ".txt"))) {
      missing += (missing.empty() ? "" : ", ") + std::string(f);
    }
  }
  ThrowInput("{} is not a COLMAP model folder (missing {})", dir.string(),
             missing.empty() ? "a consistent set of .bin or .txt files" : missing);
}

Reconstruction ReadReconstruction(const fs::path& dir) { return ReadReconstruction(dir, DetectModelFormat(dir)); }

Reconstruction ReadReconstruction(const fs::path& dir, ModelFormat format) {
  const bool bin = format == ModelFormat::kBinary;
  const std::string ext = bin ? ".bin" : ".txt";
  Reconstruction rec;
  rec.cameras = ReadOne(dir / ("cameras" + ext), bin, [&](std::istream& in) {
    return bin ? ReadCamerasBinary(in) : ReadCamerasText(in);
  });
  rec.images = ReadOne(dir / ("images" + ext), bin, [&](std::istream& in) {
    return bin ? ReadImagesBinary(in) : ReadImagesText(in);
  });
  rec.points3D = ReadOne(dir / ("points3D" + ext), bin, [&](std::istream& in) {
    return bin ? ReadPoints3DBinary(in) : ReadPoints3DText(in);
  });
  try {
    rec.Check();
  } catch (const InputError& e) {
    ThrowInput("{}: {}", dir.string(), e.what());
  }
  return rec;
}

void WriteReconstruction(const Reconstruction& rec, const fs::path& dir, ModelFormat format) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) ThrowError("cannot create {}: {}", dir.string(), ec.message());
  const bool bin = format == ModelFormat::kBinary;
  const std::string ext = bin ? ".bin" : ".txt";
  {
    AtomicOutputFile f(dir / ("cameras" + ext), bin);
    bin ? WriteCamerasBinary(rec.cameras, f.stream()) : WriteCamerasText(rec.cameras, f.stream());
    f.Commit();
  }
  {
    AtomicOutputFile f(dir / ("images" + ext), bin);
    bin ? WriteImagesBinary(rec.images, f.stream()) : WriteImagesText(rec.images, f.stream());
    f.Commit();
  }
  {
    AtomicOutputFile f(dir / ("points3D" + ext), bin);
    bin ? WritePoints3DBinary(rec.points3D, f.stream()) : WritePoints3DText(rec.points3D, f.stream());
    f.Commit();
  }
}

}  // namespace carf::colmap
