#include "carf/splat/ply_io.h"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "carf/core/error.h"
#include "test_scenes.h"
#include "testing/test_util.h"

namespace carf::splat {
namespace {

GaussianSet SmallSet(int degree, int extra, unsigned seed) {
  testing::SceneOptions o;
  o.num = 17;
  o.sh_degree = degree;
  o.num_extra = extra;
  return testing::RandomScene(testing::TestCamera(64, 64), o, seed);
}

void ExpectSetsEqual(const GaussianSet& a, const GaussianSet& b) {
  EXPECT_EQ(a.sh_degree, b.sh_degree);
  EXPECT_EQ(a.num_extra, b.num_extra);
  EXPECT_EQ(a.means, b.means);
  EXPECT_EQ(a.log_scales, b.log_scales);
  EXPECT_EQ(a.logit_opacities, b.logit_opacities);
  EXPECT_EQ(a.sh, b.sh);
  EXPECT_EQ(a.extra, b.extra);
  ASSERT_EQ(a.rotations.size(), b.rotations.size());
  for (size_t i = 0; i < a.rotations.size(); ++i) EXPECT_NEAR(a.rotations[i], b.rotations[i], 1e-7);
}

std::string Header(const std::vector<std::string>& props, size_t n, const std::string& type = "float") {
  std::string h = "ply\nformat binary_little_endian 1.0\ncomment made by a test\nelement vertex " + std::to_string(n) + "\n";
  for (const auto& p : props) h += "property " + type + " " + p + "\n";
  return h + "end_header\n";
}

void Append(std::string* s, float v) { s->append(reinterpret_cast<const char*>(&v), 4); }

TEST(PlyIo, RoundTripIsExactForEverySHDegree) {
  for (int degree = 0; degree <= 3; ++degree) {
    const GaussianSet g = SmallSet(degree, degree == 2 ? 4 : 0, 10 + degree);
    std::stringstream ss;
    WriteGaussiansPly(g, ss);
    ExpectSetsEqual(g, ReadGaussiansPly(ss, "mem.ply"));
  }
}

TEST(PlyIo, WritesTheInriaLayout) {
  const GaussianSet g = SmallSet(3, 0, 1);
  std::stringstream ss;
  WriteGaussiansPly(g, ss);
  const std::string s = ss.str();
  const size_t end = s.find("end_header\n") + std::strlen("end_header\n");
  std::vector<std::string> expected = {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"};
  for (int i = 0; i < 45; ++i) expected.push_back("f_rest_" + std::to_string(i));
  for (const char* p : {"opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"})
    expected.push_back(p);
  EXPECT_EQ(s.substr(0, end), Header(expected, g.size()).substr(0, 36) + s.substr(36, end - 36));
  std::istringstream hs(s.substr(0, end));
  std::string line;
  std::vector<std::string> props;
  while (std::getline(hs, line))
    if (line.rfind("property float ", 0) == 0) props.push_back(line.substr(15));
  EXPECT_EQ(props, expected);
  ASSERT_EQ(s.size() - end, g.size() * expected.size() * 4);
  // Row 0: f_rest is channel-major (15 red coefficients, then green, then blue).
  std::vector<float> row(expected.size());
  std::memcpy(row.data(), s.data() + end, row.size() * 4);
  const int K = 16;
  EXPECT_EQ(row[6], g.sh[0]);                       // f_dc_0 = sh[k=0][R]
  EXPECT_EQ(row[9 + 0], g.sh[1 * 3 + 0]);           // f_rest_0 = sh[k=1][R]
  EXPECT_EQ(row[9 + 1], g.sh[2 * 3 + 0]);           // f_rest_1 = sh[k=2][R]
  EXPECT_EQ(row[9 + 15], g.sh[1 * 3 + 1]);          // f_rest_15 = sh[k=1][G]
  EXPECT_EQ(row[9 + 44], g.sh[(K - 1) * 3 + 2]);    // f_rest_44 = sh[k=15][B]
  EXPECT_EQ(row[54], g.logit_opacities[0]);
  EXPECT_EQ(row[55], g.log_scales[0]);
  EXPECT_EQ(row[58], g.rotations[0]);               // rot_0 = w
}

TEST(PlyIo, ReadsOtherTrainersByPropertyName) {
  // Degree 1, no normals, shuffled order, a double-typed coordinate, colour
  // bytes we do not use, and a face element after the vertices.
  std::string h = "ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
                  "property float rot_1\nproperty float rot_0\nproperty float rot_2\nproperty float rot_3\n"
                  "property float opacity\nproperty double x\nproperty float y\nproperty float z\n"
                  "property uchar red\n";
  for (int i = 8; i >= 0; --i) h += "property float f_rest_" + std::to_string(i) + "\n";
  h += "property float scale_2\nproperty float scale_1\nproperty float scale_0\n"
       "property float f_dc_2\nproperty float f_dc_1\nproperty float f_dc_0\n"
       "element face 0\nproperty list uchar int vertex_indices\nend_header\n";
  std::string data = h;
  for (int v = 0; v < 2; ++v) {
    const float b = 10.0f * v;
    Append(&data, 0.0f);  // rot_1
    Append(&data, 2.0f);  // rot_0 (unnormalised w)
    Append(&data, 0.0f);
    Append(&data, 0.0f);
    Append(&data, b + 0.5f);  // opacity
    const double x = b + 1.25;
    data.append(reinterpret_cast<const char*>(&x), 8);
    Append(&data, b + 2);
    Append(&data, b + 3);
    data.push_back(char(200));
    for (int i = 8; i >= 0; --i) Append(&data, b + 100 + i);  // f_rest_i = 100 + i
    Append(&data, b - 3);
    Append(&data, b - 2);
    Append(&data, b - 1);
    Append(&data, b + 0.3f);
    Append(&data, b + 0.2f);
    Append(&data, b + 0.1f);
  }
  std::istringstream in(data);
  const GaussianSet g = ReadGaussiansPly(in, "foreign.ply");
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g.sh_degree, 1);
  EXPECT_EQ(g.num_extra, 0);
  EXPECT_EQ(g.means[3], 11.25f);
  EXPECT_EQ(g.means[5], 13.0f);
  EXPECT_EQ(g.logit_opacities[1], 10.5f);
  EXPECT_EQ(g.log_scales[3], 9.0f);   // scale_0
  EXPECT_EQ(g.log_scales[5], 7.0f);   // scale_2
  EXPECT_EQ(g.rotations[0], 1.0f);    // normalised
  EXPECT_EQ(g.sh[0], 0.1f);           // f_dc_0
  EXPECT_EQ(g.sh[2], 0.3f);
  // sh[k][c] = f_rest[c*3 + k-1].
  EXPECT_EQ(g.sh[1 * 3 + 0], 100.0f);
  EXPECT_EQ(g.sh[3 * 3 + 0], 102.0f);
  EXPECT_EQ(g.sh[1 * 3 + 1], 103.0f);
  EXPECT_EQ(g.sh[3 * 3 + 2], 108.0f);
}

void ExpectInputError(const std::string& data, const std::string& needle) {
  carf::testing::TempDir tmp;
  const fs::path path = tmp / "broken.ply";
  std::ofstream(path, std::ios::binary) << data;
  try {
    ReadGaussiansPly(path);
    ADD_FAILURE() << "no error for " << needle;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(PlyIo, BadFilesAreInputErrorsNamingTheFile) {
  const GaussianSet g = SmallSet(1, 0, 3);
  std::stringstream ss;
  WriteGaussiansPly(g, ss);
  const std::string good = ss.str();
  ExpectInputError(good.substr(0, good.size() - 7), "truncated");
  ExpectInputError(good.substr(0, 60), "truncated PLY header");
  ExpectInputError("not a ply\n", "not a PLY");
  std::string ascii = good;
  ascii.replace(ascii.find("binary_little_endian"), 20, "ascii");
  ExpectInputError(ascii, "ascii");
  std::string big = good;
  big.replace(big.find("binary_little_endian"), 20, "binary_big_endian");
  ExpectInputError(big, "binary_big_endian");
  std::string missing = good;
  missing.replace(missing.find("property float rot_3"), 20, "property float rot_9");
  ExpectInputError(missing, "rot_3");
  std::string odd_rest = good;
  odd_rest.replace(odd_rest.find("property float f_rest_8\n"), 24, "");
  ExpectInputError(odd_rest, "f_rest");
  ExpectInputError(Header({"x", "y", "z"}, 0), "f_dc_0");
  // Parses, but is damaged: bytes after the declared vertices, a value that is not a number.
  ExpectInputError(good + "xyz", "data continues after the 17 vertices the header declares");
  GaussianSet bad = g;
  bad.log_scales[2 * 3 + 1] = std::numeric_limits<float>::infinity();
  std::stringstream bs;
  WriteGaussiansPly(bad, bs);
  ExpectInputError(bs.str(), "vertex 2: property 'scale_1' is inf, not a finite number");
  EXPECT_THROW(ReadGaussiansPly(fs::path("/nonexistent/dir/p.ply")), InputError);
}

TEST(PlyIo, FileWriteIsAtomicAndReadable) {
  carf::testing::TempDir tmp;
  const GaussianSet g = SmallSet(3, 2, 4);
  WriteGaussiansPly(g, tmp / "point_cloud.ply");
  ExpectSetsEqual(g, ReadGaussiansPly(tmp / "point_cloud.ply"));
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(tmp.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);
}

}  // namespace
}  // namespace carf::splat
