#include "carf/colmap/database.h"

#include <sqlite3.h>

#include <cstring>

#include "carf/core/error.h"

namespace carf::colmap {
namespace {

// COLMAP 3.8's schema for the tables the toolkit reads or writes.
constexpr const char* kSchema = R"SQL(
CREATE TABLE IF NOT EXISTS cameras (camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  model INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL, params BLOB,
  prior_focal_length INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS images (image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  name TEXT NOT NULL UNIQUE, camera_id INTEGER NOT NULL, prior_qw REAL, prior_qx REAL,
  prior_qy REAL, prior_qz REAL, prior_tx REAL, prior_ty REAL, prior_tz REAL,
  CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),
  FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));
CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);
CREATE TABLE IF NOT EXISTS keypoints (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL,
  cols INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS descriptors (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL,
  cols INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS matches (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL,
  cols INTEGER NOT NULL, data BLOB);
CREATE TABLE IF NOT EXISTS two_view_geometries (pair_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL, F BLOB, E BLOB,
  H BLOB, qvec BLOB, tvec BLOB);
)SQL";

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql, const fs::path& path) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
      ThrowInput("{}: {} (is it a COLMAP database?)", path.string(), sqlite3_errmsg(db));
    }
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  sqlite3_stmt* get() { return stmt_; }

 private:
  sqlite3_stmt* stmt_ = nullptr;
};

}  // namespace

uint64_t PairIdFromImageIds(image_t id1, image_t id2) {
  if (id1 > id2) std::swap(id1, id2);
  return kMaxNumImages * id1 + id2;
}

void ImageIdsFromPairId(uint64_t pair_id, image_t* id1, image_t* id2) {
  *id2 = static_cast<image_t>(pair_id % kMaxNumImages);
  *id1 = static_cast<image_t>((pair_id - *id2) / kMaxNumImages);
}

Database::Database(const fs::path& path, Mode mode) : path_(path) {
  if (mode == Mode::kReadOnly && !fs::is_regular_file(path)) {
    ThrowInput("database {} does not exist", path.string());
  }
  const int flags = mode == Mode::kReadOnly ? SQLITE_OPEN_READONLY
                                            : (SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  if (sqlite3_open_v2(path.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    ThrowInput("cannot open database {}: {}", path.string(), msg);
  }
  // A file that is not SQLite fails on the first query; probe now for a clear
  // error. The destructor does not run for a constructor that throws, so the
  // handle is closed here (found by fuzzing: a leak per refused file).
  try {
    if (mode == Mode::kReadWrite) {
      Exec(kSchema);
    } else {
      Statement probe(db_, "SELECT COUNT(*) FROM sqlite_master", path_);
      if (sqlite3_step(probe.get()) != SQLITE_ROW) ThrowInput("{} is not a SQLite database", path.string());
    }
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

Database::~Database() {
  if (db_) sqlite3_close(db_);
}

void Database::Exec(const std::string& sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    ThrowInput("{}: {}", path_.string(), msg);
  }
}

std::vector<Camera> Database::ReadCameras() const {
  std::vector<Camera> cameras;
  Statement st(db_, "SELECT camera_id, model, width, height, params FROM cameras ORDER BY camera_id", path_);
  while (sqlite3_step(st.get()) == SQLITE_ROW) {
    Camera c;
    c.camera_id = static_cast<camera_t>(sqlite3_column_int64(st.get(), 0));
    const int model = sqlite3_column_int(st.get(), 1);
    if (!IsValidCameraModelId(model)) ThrowInput("{}: camera {} has unknown model {}", path_.string(), c.camera_id, model);
    c.model_id = static_cast<CameraModelId>(model);
    c.width = static_cast<uint64_t>(sqlite3_column_int64(st.get(), 2));
    c.height = static_cast<uint64_t>(sqlite3_column_int64(st.get(), 3));
    const int bytes = sqlite3_column_bytes(st.get(), 4);
    const int expected = CameraModelNumParams(c.model_id);
    if (bytes != expected * static_cast<int>(sizeof(double))) {
      ThrowInput("{}: camera {} has {} parameter bytes, expected {}", path_.string(), c.camera_id, bytes,
                 expected * sizeof(double));
    }
    c.params.resize(expected);
    std::memcpy(c.params.data(), sqlite3_column_blob(st.get(), 4), bytes);
    cameras.push_back(std::move(c));
  }
  return cameras;
}

std::vector<DatabaseImage> Database::ReadImages() const {
  std::vector<DatabaseImage> images;
  Statement st(db_, "SELECT image_id, name, camera_id FROM images ORDER BY image_id", path_);
  while (sqlite3_step(st.get()) == SQLITE_ROW) {
    DatabaseImage im;
    im.image_id = static_cast<image_t>(sqlite3_column_int64(st.get(), 0));
    const auto* name = sqlite3_column_text(st.get(), 1);
    im.name = name ? reinterpret_cast<const char*>(name) : "";
    im.camera_id = static_cast<camera_t>(sqlite3_column_int64(st.get(), 2));
    images.push_back(std::move(im));
  }
  return images;
}

std::vector<TwoViewGeometryRecord> Database::ReadTwoViewGeometries() const {
  std::vector<TwoViewGeometryRecord> out;
  Statement st(db_, "SELECT pair_id, rows, config FROM two_view_geometries ORDER BY pair_id", path_);
  while (sqlite3_step(st.get()) == SQLITE_ROW) {
    TwoViewGeometryRecord r;
    ImageIdsFromPairId(static_cast<uint64_t>(sqlite3_column_int64(st.get(), 0)), &r.image_id1, &r.image_id2);
    r.num_inliers = sqlite3_column_int(st.get(), 1);
    r.config = sqlite3_column_int(st.get(), 2);
    out.push_back(r);
  }
  return out;
}

int Database::NumKeypoints(image_t image_id) const {
  Statement st(db_, "SELECT rows FROM keypoints WHERE image_id = ?", path_);
  sqlite3_bind_int64(st.get(), 1, image_id);
  return sqlite3_step(st.get()) == SQLITE_ROW ? sqlite3_column_int(st.get(), 0) : 0;
}

int Database::NumRows(const std::string& table) const {
  Statement st(db_, "SELECT COUNT(*) FROM " + table, path_);
  return sqlite3_step(st.get()) == SQLITE_ROW ? sqlite3_column_int(st.get(), 0) : 0;
}

camera_t Database::WriteCamera(const Camera& camera, bool use_given_id) {
  camera.Check();
  Statement st(db_,
               use_given_id ? "INSERT INTO cameras(camera_id, model, width, height, params, prior_focal_length) VALUES(?, ?, ?, ?, ?, 0)"
                            : "INSERT INTO cameras(model, width, height, params, prior_focal_length) VALUES(?, ?, ?, ?, 0)",
               path_);
  int k = 1;
  if (use_given_id) sqlite3_bind_int64(st.get(), k++, camera.camera_id);
  sqlite3_bind_int(st.get(), k++, static_cast<int>(camera.model_id));
  sqlite3_bind_int64(st.get(), k++, static_cast<sqlite3_int64>(camera.width));
  sqlite3_bind_int64(st.get(), k++, static_cast<sqlite3_int64>(camera.height));
  sqlite3_bind_blob(st.get(), k++, camera.params.data(), static_cast<int>(camera.params.size() * sizeof(double)),
                    SQLITE_TRANSIENT);
  if (sqlite3_step(st.get()) != SQLITE_DONE) ThrowError("{}: {}", path_.string(), sqlite3_errmsg(db_));
  return static_cast<camera_t>(sqlite3_last_insert_rowid(db_));
}

image_t Database::WriteImage(const DatabaseImage& image, bool use_given_id) {
  Statement st(db_,
               use_given_id ? "INSERT INTO images(image_id, name, camera_id) VALUES(?, ?, ?)"
                            : "INSERT INTO images(name, camera_id) VALUES(?, ?)",
               path_);
  int k = 1;
  if (use_given_id) sqlite3_bind_int64(st.get(), k++, image.image_id);
  sqlite3_bind_text(st.get(), k++, image.name.c_str(), -1, SQLITE_TRANSIENT);
  sqlite3_bind_int64(st.get(), k++, image.camera_id);
  if (sqlite3_step(st.get()) != SQLITE_DONE) ThrowError("{}: {}", path_.string(), sqlite3_errmsg(db_));
  return static_cast<image_t>(sqlite3_last_insert_rowid(db_));
}

void Database::WriteTwoViewGeometry(const TwoViewGeometryRecord& r) {
  // Inlier matches are stored as a rows x 2 uint32 matrix of keypoint indices;
  // the toolkit only needs the count, so it writes index pairs 0..rows-1.
  std::vector<uint32_t> data(2 * static_cast<size_t>(std::max(0, r.num_inliers)));
  for (int i = 0; i < r.num_inliers; ++i) data[2 * i] = data[2 * i + 1] = static_cast<uint32_t>(i);
  Statement st(db_, "INSERT OR REPLACE INTO two_view_geometries(pair_id, rows, cols, data, config) VALUES(?, ?, 2, ?, ?)",
               path_);
  sqlite3_bind_int64(st.get(), 1, static_cast<sqlite3_int64>(PairIdFromImageIds(r.image_id1, r.image_id2)));
  sqlite3_bind_int(st.get(), 2, r.num_inliers);
  sqlite3_bind_blob(st.get(), 3, data.data(), static_cast<int>(data.size() * sizeof(uint32_t)), SQLITE_TRANSIENT);
  sqlite3_bind_int(st.get(), 4, r.config);
  if (sqlite3_step(st.get()) != SQLITE_DONE) ThrowError("{}: {}", path_.string(), sqlite3_errmsg(db_));
}

}  // namespace carf::colmap
