#include "carf/colmap/reconstruction_io.h"

#include <gtest/gtest.h>

#include <cstring>
#include <sstream>
#include <streambuf>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "model_factory.h"
#include "testing/test_util.h"

namespace carf::colmap {
namespace {

using testing::MakeRandomReconstruction;
using testing::ModelsEqual;

TEST(ReconstructionIo, FactoryModelIsConsistentAndProjects) {
  const Reconstruction rec = MakeRandomReconstruction(1);
  EXPECT_NO_THROW(rec.Check());
  // Observations are projections plus <= 0.3 px noise per axis.
  EXPECT_LT(rec.MeanReprojectionError(), 0.43);
  EXPECT_GT(rec.MeanReprojectionError(), 0.01);
}

TEST(ReconstructionIo, BinaryRoundTripIsExactForEveryCameraModel) {
  carf::testing::TempDir tmp;
  const Reconstruction rec = MakeRandomReconstruction(2);
  ASSERT_EQ(rec.cameras.size(), AllCameraModelIds().size());
  WriteReconstruction(rec, tmp / "bin", ModelFormat::kBinary);
  EXPECT_EQ(DetectModelFormat(tmp / "bin"), ModelFormat::kBinary);
  EXPECT_TRUE(ModelsEqual(rec, ReadReconstruction(tmp / "bin"), 0.0));
}

TEST(ReconstructionIo, TextRoundTripIsExactForEveryCameraModel) {
  carf::testing::TempDir tmp;
  const Reconstruction rec = MakeRandomReconstruction(3);
  WriteReconstruction(rec, tmp / "txt", ModelFormat::kText);
  EXPECT_EQ(DetectModelFormat(tmp / "txt"), ModelFormat::kText);
  // 17 significant digits round-trip IEEE doubles exactly.
  EXPECT_TRUE(ModelsEqual(rec, ReadReconstruction(tmp / "txt"), 0.0));
}

TEST(ReconstructionIo, StreamsRoundTripAndTextHasColmapHeader) {
  const Reconstruction rec = MakeRandomReconstruction(4, 5, 20);
  std::stringstream ss;
  WriteCamerasText(rec.cameras, ss);
  EXPECT_EQ(ss.str().rfind("# Camera list with one line of data per camera:\n", 0), 0u);
  EXPECT_EQ(ReadCamerasText(ss).size(), rec.cameras.size());
  std::stringstream bs;
  WriteImagesBinary(rec.images, bs);
  EXPECT_EQ(ReadImagesBinary(bs).size(), rec.images.size());
}

TEST(ReconstructionIo, ImageWithoutPointsHasEmptySecondLine) {
  Reconstruction rec;
  rec.cameras[1] = Camera::Pinhole(1, 100, 100, 50, 50, 50, 50);
  Image im;
  im.image_id = 3;
  im.camera_id = 1;
  im.name = "a b.png";  // names may hold spaces
  rec.images[3] = im;
  std::stringstream ss;
  WriteImagesText(rec.images, ss);
  const auto images = ReadImagesText(ss);
  ASSERT_EQ(images.size(), 1u);
  EXPECT_EQ(images.at(3).name, "a b.png");
  EXPECT_TRUE(images.at(3).points2D.empty());
}

TEST(ReconstructionIo, TruncatedBinaryFilesAreInputErrorsNamingTheFile) {
  carf::testing::TempDir tmp;
  const Reconstruction rec = MakeRandomReconstruction(5, 6, 30);
  WriteReconstruction(rec, tmp / "m", ModelFormat::kBinary);
  for (const char* name : {"cameras.bin", "images.bin", "points3D.bin"}) {
    const std::string full = ReadFile(tmp / "m" / name);
    // Every cut point must fail cleanly (never crash, never return a partial model).
    for (size_t cut = 0; cut < full.size(); cut += std::max<size_t>(1, full.size() / 97)) {
      carf::testing::TempDir t2;
      WriteReconstruction(rec, t2 / "m", ModelFormat::kBinary);
      WriteFileAtomic(t2 / "m" / name, full.substr(0, cut));
      try {
        ReadReconstruction(t2 / "m");
        ADD_FAILURE() << name << " cut at " << cut << " was accepted";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      }
    }
  }
}

// The counts fix where each file ends: bytes left over are damage.
TEST(ReconstructionIo, BytesAfterTheDeclaredDataAreInputErrors) {
  const Reconstruction rec = MakeRandomReconstruction(5, 6, 30);
  for (const char* name : {"cameras.bin", "images.bin", "points3D.bin"}) {
    carf::testing::TempDir t;
    WriteReconstruction(rec, t / "m", ModelFormat::kBinary);
    WriteFileAtomic(t / "m" / name, ReadFile(t / "m" / name) + std::string(3, '\0'));
    try {
      ReadReconstruction(t / "m");
      ADD_FAILURE() << name << " with 3 extra bytes was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("data continues after the"), std::string::npos) << e.what();
    }
  }
}

// A binary file whose elements come in the given order (COLMAP writes ids
// ascending, but a file is still valid without that).
template <typename Map, typename Write>
std::string BinaryInOrder(const Map& map, const std::vector<typename Map::key_type>& order, Write write) {
  uint64_t n = order.size();
  std::string out(reinterpret_cast<const char*>(&n), sizeof(n));
  for (const auto& id : order) {
    std::ostringstream one;
    write(Map{{id, map.at(id)}}, one);
    out += one.str().substr(sizeof(uint64_t));
  }
  return out;
}

template <typename Map>
std::vector<typename Map::key_type> Keys(const Map& map) {
  std::vector<typename Map::key_type> keys;
  for (const auto& [id, v] : map) keys.push_back(id);
  return keys;
}

// The same model with ids far apart (image ids by 100,003, point ids by
// 2^40), so that lookups cannot rely on ids being dense.
Reconstruction WithSparseIds(const Reconstruction& rec) {
  auto image_id = [](image_t id) { return static_cast<image_t>(id * 100003u); };
  auto point_id = [](point3D_t id) { return id << 40; };
  Reconstruction out;
  out.cameras = rec.cameras;
  for (auto [id, im] : rec.images) {
    im.image_id = image_id(id);
    for (auto& p : im.points2D) {
      if (p.HasPoint3D()) p.point3D_id = point_id(p.point3D_id);
    }
    out.images[im.image_id] = im;
  }
  for (auto [id, p] : rec.points3D) {
    for (auto& el : p.track) el.image_id = image_id(el.image_id);
    out.points3D[point_id(id)] = p;
  }
  return out;
}

TEST(ReconstructionIo, BinaryElementsOutOfIdOrderReadTheSame) {
  for (const Reconstruction& rec : {MakeRandomReconstruction(8, 9, 40), WithSparseIds(MakeRandomReconstruction(8, 9, 40))}) {
    carf::testing::TempDir t;
    WriteReconstruction(rec, t / "m", ModelFormat::kBinary);
    auto cameras = Keys(rec.cameras), images = Keys(rec.images);
    auto points = Keys(rec.points3D);
    std::reverse(cameras.begin(), cameras.end());
    std::rotate(images.begin(), images.begin() + 4, images.end());
    std::swap(points[3], points[30]);
    std::reverse(points.begin() + 10, points.begin() + 20);
    WriteFileAtomic(t / "m" / "cameras.bin", BinaryInOrder(rec.cameras, cameras, WriteCamerasBinary));
    WriteFileAtomic(t / "m" / "images.bin", BinaryInOrder(rec.images, images, WriteImagesBinary));
    WriteFileAtomic(t / "m" / "points3D.bin", BinaryInOrder(rec.points3D, points, WritePoints3DBinary));
    EXPECT_TRUE(ModelsEqual(rec, ReadReconstruction(t / "m"), 0.0));

    // A repeated id is refused wherever it comes.
    for (size_t k : {size_t{0}, size_t{5}, points.size() - 1}) {
      auto repeated = points;
      repeated.insert(repeated.begin() + k, points[points.size() / 2]);
      WriteFileAtomic(t / "m" / "points3D.bin", BinaryInOrder(rec.points3D, repeated, WritePoints3DBinary));
      try {
        ReadReconstruction(t / "m");
        ADD_FAILURE() << "a repeated point id at " << k << " was accepted";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("points3D.bin: duplicate 3D point id"), std::string::npos) << e.what();
      }
    }
    images.insert(images.begin() + 2, images.back());
    WriteFileAtomic(t / "m" / "images.bin", BinaryInOrder(rec.images, images, WriteImagesBinary));
    EXPECT_THROW(ReadReconstruction(t / "m"), InputError);
  }
}

// A count damaged into a huge number must be refused as truncated data, not
// reserved (which would throw bad_alloc or exhaust memory).
TEST(ReconstructionIo, HugeDamagedCountsAreRefusedWithoutAllocating) {
  const Reconstruction rec = MakeRandomReconstruction(9, 5, 20);
  const std::string name = rec.images.begin()->second.name;
  // Offsets of the counts: the file's count, an image's 2D point count, a
  // point's track length.
  const std::vector<std::pair<const char*, size_t>> counts = {
      {"cameras.bin", 0}, {"images.bin", 0}, {"images.bin", 8 + 4 + 32 + 24 + 4 + name.size() + 1},
      {"points3D.bin", 0}, {"points3D.bin", 8 + 8 + 24 + 3 + 8}};
  for (const auto& [file, offset] : counts) {
    for (const uint64_t huge : {uint64_t{1} << 34, uint64_t{1} << 61, ~uint64_t{0}}) {
      carf::testing::TempDir t;
      WriteReconstruction(rec, t / "m", ModelFormat::kBinary);
      std::string bytes = ReadFile(t / "m" / file);
      std::memcpy(&bytes[offset], &huge, sizeof(huge));
      WriteFileAtomic(t / "m" / file, bytes);
      try {
        ReadReconstruction(t / "m");
        ADD_FAILURE() << file << " with count " << huge << " at " << offset << " was accepted";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("truncated data"), std::string::npos) << e.what();
      }
    }
  }
}

// A stream that cannot seek (a pipe) gives the reader no length to check
// counts against; it must still read a sound model and refuse a damaged one.
class ForwardOnlyBuf : public std::streambuf {
 public:
  explicit ForwardOnlyBuf(std::string bytes) : bytes_(std::move(bytes)) {
    setg(bytes_.data(), bytes_.data(), bytes_.data() + bytes_.size());
  }

 private:
  std::string bytes_;
};

TEST(ReconstructionIo, BinaryStreamsThatCannotSeekAreRead) {
  const Reconstruction rec = MakeRandomReconstruction(10, 6, 300);
  std::ostringstream points;
  WritePoints3DBinary(rec.points3D, points);
  ForwardOnlyBuf buf(points.str());
  std::istream in(&buf);
  ASSERT_EQ(in.tellg(), std::istream::pos_type(-1));
  Reconstruction back = rec;
  back.points3D = ReadPoints3DBinary(in);
  EXPECT_TRUE(ModelsEqual(rec, back, 0.0));

  std::string damaged = points.str();
  const uint64_t huge = uint64_t{1} << 60;
  std::memcpy(&damaged[8 + 8 + 24 + 3 + 8], &huge, sizeof(huge));
  ForwardOnlyBuf damaged_buf(damaged);
  std::istream damaged_in(&damaged_buf);
  EXPECT_THROW(ReadPoints3DBinary(damaged_in), InputError);
}

TEST(ReconstructionIo, CheckFindsBrokenReferencesWithSparseIds) {
  const Reconstruction sparse = WithSparseIds(MakeRandomReconstruction(7, 4, 10));
  EXPECT_NO_THROW(sparse.Check());
  Reconstruction rec = sparse;
  rec.points3D.begin()->second.track.push_back({77, 0});
  EXPECT_THROW(rec.Check(), InputError);
  rec = sparse;
  rec.points3D.begin()->second.track[0].point2D_idx = 100000;
  EXPECT_THROW(rec.Check(), InputError);
  rec = sparse;
  rec.images.begin()->second.points2D[0].point3D_id = 5;  // no such point
  EXPECT_THROW(rec.Check(), InputError);
  rec = sparse;
  rec.images.begin()->second.points2D[0].point3D_id = (uint64_t{1000} << 40) + 1;  // between two ids
  EXPECT_THROW(rec.Check(), InputError);
}

TEST(ReconstructionIo, ImageReferencingMissingCameraIsRejected) {
  carf::testing::TempDir tmp;
  Reconstruction rec = MakeRandomReconstruction(6, 4, 10);
  rec.images.begin()->second.camera_id = 999;
  WriteReconstruction(rec, tmp / "m", ModelFormat::kText);
  try {
    ReadReconstruction(tmp / "m");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("camera 999"), std::string::npos) << e.what();
  }
}

TEST(ReconstructionIo, BrokenTracksAreRejected) {
  Reconstruction rec = MakeRandomReconstruction(7, 4, 10);
  rec.points3D.begin()->second.track.push_back({77, 0});
  EXPECT_THROW(rec.Check(), InputError);
  rec = MakeRandomReconstruction(7, 4, 10);
  rec.points3D.begin()->second.track[0].point2D_idx = 100000;
  EXPECT_THROW(rec.Check(), InputError);
  rec = MakeRandomReconstruction(7, 4, 10);
  rec.images.begin()->second.points2D[0].point3D_id = 5;  // no such point
  EXPECT_THROW(rec.Check(), InputError);
  rec = MakeRandomReconstruction(7, 4, 10);
  rec.images.begin()->second.points2D[0].point3D_id = 1001;  // between two ids (1000 + 7 j)
  EXPECT_THROW(rec.Check(), InputError);
  rec = MakeRandomReconstruction(7, 4, 10);
  rec.images.begin()->second.points2D[0].point3D_id = 1000 + 7 * 10;  // just past the last
  EXPECT_THROW(rec.Check(), InputError);
}

TEST(ReconstructionIo, MalformedTextIsInputError) {
  for (const std::string bad : {"1 PINHOLE 640 480 500 500 320\n", "1 NOPE 640 480 1 2 3\n",
                                "x PINHOLE 640 480 1 2 3 4\n", "1 PINHOLE 640 480 1 2 3 4 zz\n"}) {
    std::stringstream ss(bad);
    EXPECT_THROW(ReadCamerasText(ss), InputError) << bad;
  }
  std::stringstream im("1 1 0 0 0 0 0 0 1 a.png\n1.0 2.0\n");
  EXPECT_THROW(ReadImagesText(im), InputError);
  std::stringstream pt("1 0 0 0 255 0 300 0.5\n");
  EXPECT_THROW(ReadPoints3DText(pt), InputError);
}

TEST(ReconstructionIo, DetectFormatNamesWhatIsMissing) {
  carf::testing::TempDir tmp;
  fs::create_directories(tmp / "m");
  WriteFileAtomic(tmp / "m" / "cameras.bin", "");
  try {
    DetectModelFormat(tmp / "m");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("images, points3D"), std::string::npos) << e.what();
  }
  EXPECT_THROW(DetectModelFormat(tmp / "none"), InputError);
  EXPECT_FALSE(IsModelDirectory(tmp / "m"));
}

}  // namespace
}  // namespace carf::colmap
