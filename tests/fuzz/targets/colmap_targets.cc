// COLMAP sparse models (bin and txt, one target per file) and database.db.
#include "carf/colmap/database.h"
#include "carf/colmap/reconstruction_io.h"
#include "fuzz_target.h"
#include "seed_models.h"

namespace carf::fuzz {
namespace {

// The fuzzed file beside the other two of a valid model, read as a folder
// (so Reconstruction::Check's cross-file consistency is fuzzed too).
void FuzzModelFile(const FuzzInput& input, const std::string& fuzzed, colmap::ModelFormat format) {
  const std::string ext = format == colmap::ModelFormat::kBinary ? ".bin" : ".txt";
  for (const char* stem : {"cameras", "images", "points3D"}) {
    const std::string name = stem + ext;
    if (name != fuzzed + ext) input.WriteOther("model/" + name, TinyColmapModel().at(name));
  }
  const fs::path file = input.WriteFile("model/" + fuzzed + ext);
  ExpectValueOrInputError(file, [&] { colmap::ReadReconstruction(input.dir() / "model", format); });
}

}  // namespace

CARF_FUZZ_TARGET(colmap_cameras_bin) { FuzzModelFile(input, "cameras", colmap::ModelFormat::kBinary); }
CARF_FUZZ_TARGET(colmap_images_bin) { FuzzModelFile(input, "images", colmap::ModelFormat::kBinary); }
CARF_FUZZ_TARGET(colmap_points3D_bin) { FuzzModelFile(input, "points3D", colmap::ModelFormat::kBinary); }
CARF_FUZZ_TARGET(colmap_cameras_txt) { FuzzModelFile(input, "cameras", colmap::ModelFormat::kText); }
CARF_FUZZ_TARGET(colmap_images_txt) { FuzzModelFile(input, "images", colmap::ModelFormat::kText); }
CARF_FUZZ_TARGET(colmap_points3D_txt) { FuzzModelFile(input, "points3D", colmap::ModelFormat::kText); }

// The rows carf_sfm and carf_mine_pairs read from a user's database.
CARF_FUZZ_TARGET(colmap_database) {
  const fs::path file = input.WriteFile("database.db");
  ExpectValueOrInputError(file, [&] {
    colmap::Database db(file, colmap::Database::Mode::kReadOnly);
    const auto images = db.ReadImages();
    db.ReadCameras();
    db.ReadTwoViewGeometries();
    for (const auto& image : images) db.NumKeypoints(image.image_id);
  });
}

}  // namespace carf::fuzz
