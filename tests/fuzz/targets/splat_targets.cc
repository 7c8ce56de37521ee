// Inria 3DGS PLY files (point_cloud.ply from any trainer).
#include "carf/splat/ply_io.h"
#include "fuzz_target.h"

namespace carf::fuzz {

CARF_FUZZ_TARGET(inria_ply) {
  const fs::path file = input.WriteFile("point_cloud.ply");
  ExpectValueOrInputError(file, [&] { splat::ReadGaussiansPly(file); });
}

}  // namespace carf::fuzz
