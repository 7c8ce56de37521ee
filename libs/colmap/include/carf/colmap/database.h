// COLMAP's database.db (SQLite), read through sqlite3: cameras, images and the
// verified two-view geometries (inlier matches per image pair). A writer for
// the same tables exists for tests and for tools that create databases.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/colmap/camera.h"
#include "carf/colmap/types.h"

struct sqlite3;

namespace carf::colmap {

namespace fs = std::filesystem;

// COLMAP's pair id: image_id1 * kMaxNumImages + image_id2 with id1 < id2.
inline constexpr uint64_t kMaxNumImages = 2147483647ull;
uint64_t PairIdFromImageIds(image_t id1, image_t id2);
void ImageIdsFromPairId(uint64_t pair_id, image_t* id1, image_t* id2);

struct DatabaseImage {
  image_t image_id = 0;
  std::string name;
  camera_t camera_id = 0;
};

struct TwoViewGeometryRecord {
  image_t image_id1 = 0;  // image_id1 < image_id2
  image_t image_id2 = 0;
  int num_inliers = 0;    // rows of the inlier match matrix
  int config = 0;         // COLMAP's TwoViewGeometry::ConfigurationType
};

class Database {
 public:
  enum class Mode { kReadOnly, kReadWrite };
  // Opens an existing database (read-write creates COLMAP's tables when missing).
  Database(const fs::path& path, Mode mode);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  std::vector<Camera> ReadCameras() const;
  std::vector<DatabaseImage> ReadImages() const;
  std::vector<TwoViewGeometryRecord> ReadTwoViewGeometries() const;
  int NumKeypoints(image_t image_id) const;
  int NumRows(const std::string& table) const;

  // Writers (read-write mode). Return the stored id.
  camera_t WriteCamera(const Camera& camera, bool use_given_id = true);
  image_t WriteImage(const DatabaseImage& image, bool use_given_id = true);
  void WriteTwoViewGeometry(const TwoViewGeometryRecord& record);

 private:
  void Exec(const std::string& sql) const;
  sqlite3* db_ = nullptr;
  fs::path path_;
};

}  // namespace carf::colmap
