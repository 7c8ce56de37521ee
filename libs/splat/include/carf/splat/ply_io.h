// PLY I/O in the layout of the Inria 3DGS reference (what most 3DGS trainers
// and viewers read and write):
//
//   element vertex N
//   property float x y z nx ny nz f_dc_0..2 f_rest_0..(3(K-1)-1) opacity
//            scale_0..2 rot_0..3  [extra_0..E-1]
//
// binary_little_endian, float32. f_rest is channel-major (all R coefficients
// of bands >= 1, then G, then B): f_rest[c*(K-1) + (k-1)] = sh[k][c].
// `opacity` is the logit, `scale_*` are log-scales, `rot_*` is (w, x, y, z).
// extra_* is this toolkit's extension for per-Gaussian channels.
//
// The reader goes by property name, so fewer SH bands (f_rest count 0, 9, 24
// or 45), missing normals, any property order, extra unknown properties and
// other numeric types (double, (u)char, (u)short, (u)int) load too. Ascii or
// big-endian files, a missing required property, list properties in the
// vertex element and truncated data are InputError naming the file.
// Quaternions are normalised on load.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <string>

#include "carf/splat/gaussians.h"

namespace carf::splat {

namespace fs = std::filesystem;

// `name` is used in error messages.
GaussianSet ReadGaussiansPly(std::istream& in, const std::string& name);
GaussianSet ReadGaussiansPly(const fs::path& path);

// Writes the Inria layout (normals written as 0); the file is replaced atomically.
void WriteGaussiansPly(const GaussianSet& gaussians, std::ostream& out);
void WriteGaussiansPly(const GaussianSet& gaussians, const fs::path& path);

}  // namespace carf::splat
