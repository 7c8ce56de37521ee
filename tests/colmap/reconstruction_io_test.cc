#include "carf/colmap/reconstruction_io.h"

#include <gtest/gtest.h>

#include <sstream>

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
