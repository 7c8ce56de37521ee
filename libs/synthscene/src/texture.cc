#include "carf/synthscene/texture.h"

#include <algorithm>
#include <cmath>

#include "carf/synthscene/random.h"

namespace carf::synth {

using Eigen::Vector2d;
using Eigen::Vector3d;

namespace {

uint64_t LatticeKey(int64_t v) { return static_cast<uint64_t>(v); }

// One mix per lattice point: textures evaluate millions of these per image,
// and a single SplitMix64 round of a linear combination decorrelates
// neighbouring lattice points well enough for visual noise.
uint64_t LatticeHash(uint64_t seed, int64_t x, int64_t y, int64_t z) {
  return Mix64(seed + LatticeKey(x) * 0x9E3779B97F4A7C15ull + LatticeKey(y) * 0xC2B2AE3D27D4EB4Full +
               LatticeKey(z) * 0x165667B19E3779F9ull);
}

double LatticeValue(uint64_t seed, int64_t x, int64_t y, int64_t z) {
  return UnitFromBits(LatticeHash(seed, x, y, z));
}

// The k-th byte of a hash as a fraction in [0, 1).
double ByteFraction(uint64_t h, int k) { return static_cast<double>((h >> (8 * k)) & 0xFF) / 256.0; }

double Quintic(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }

double Lerp(double a, double b, double t) { return a + (b - a) * t; }

Vector3d Lerp(const Vector3d& a, const Vector3d& b, double t) { return a + (b - a) * t; }

double Smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// A palette colour picked by a hash, for terrazzo chips and prints.
Vector3d PaletteColour(double u) {
  static const Vector3d kPalette[] = {
      {0.70, 0.18, 0.10}, {0.10, 0.30, 0.55}, {0.85, 0.75, 0.55}, {0.12, 0.12, 0.12},
      {0.30, 0.55, 0.25}, {0.85, 0.55, 0.15}, {0.55, 0.35, 0.60}, {0.92, 0.92, 0.88},
      {0.35, 0.20, 0.12}, {0.15, 0.55, 0.55}};
  const int n = static_cast<int>(sizeof(kPalette) / sizeof(kPalette[0]));
  return kPalette[std::min(n - 1, static_cast<int>(u * n))];
}

// Irregular chips on a jittered grid of cell size `cell`: returns coverage
// in [0, 1] (anti-aliased by a soft edge) and the chip's colour.
double Chips(uint64_t seed, const Vector2d& p, double cell, double density, Vector3d* colour) {
  const int64_t cx = static_cast<int64_t>(std::floor(p.x() / cell));
  const int64_t cy = static_cast<int64_t>(std::floor(p.y() / cell));
  double best = 0.0;
  for (int64_t dy = -1; dy <= 1; ++dy) {
    for (int64_t dx = -1; dx <= 1; ++dx) {
      const int64_t ix = cx + dx, iy = cy + dy;
      // Each byte of one hash drives one property of the cell's chip.
      const uint64_t key = LatticeHash(seed, ix, iy, 0);
      if (ByteFraction(key, 0) >= density) continue;
      const Vector2d centre((ix + ByteFraction(key, 1)) * cell, (iy + ByteFraction(key, 2)) * cell);
      const double radius = cell * (0.18 + 0.4 * ByteFraction(key, 3));
      // Orientation as a unit vector (no trigonometry in the inner loop).
      Vector2d axis(ByteFraction(key, 4) - 0.5 + 1e-3, ByteFraction(key, 5) - 0.5);
      axis.normalize();
      const double squash = 0.45 + 0.55 * ByteFraction(key, 6);
      const Vector2d q = p - centre;
      const double u = axis.x() * q.x() + axis.y() * q.y();
      const double v = (-axis.y() * q.x() + axis.x() * q.y()) / squash;
      // A chipped outline: L1 and L2 distance blended per chip.
      const double blend = ByteFraction(key, 7);
      const double dist = ((1.0 - blend) * std::sqrt(u * u + v * v) + blend * 0.75 * (std::abs(u) + std::abs(v))) / radius;
      if (dist >= 1.0) continue;
      const double cover = 1.0 - Smoothstep(0.85, 1.0, dist);
      if (cover > best) {
        best = cover;
        *colour = PaletteColour(UnitFromBits(Mix64(key)));
      }
    }
  }
  return best;
}

}  // namespace

double ValueNoise(uint64_t seed, const Vector3d& p) {
  const double fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
  const int64_t x0 = static_cast<int64_t>(fx), y0 = static_cast<int64_t>(fy), z0 = static_cast<int64_t>(fz);
  const double tx = Quintic(p.x() - fx), ty = Quintic(p.y() - fy), tz = Quintic(p.z() - fz);
  double c[2][2][2];
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) c[k][j][i] = LatticeValue(seed, x0 + i, y0 + j, z0 + k);
  const double x00 = Lerp(c[0][0][0], c[0][0][1], tx), x10 = Lerp(c[0][1][0], c[0][1][1], tx);
  const double x01 = Lerp(c[1][0][0], c[1][0][1], tx), x11 = Lerp(c[1][1][0], c[1][1][1], tx);
  return Lerp(Lerp(x00, x10, ty), Lerp(x01, x11, ty), tz);
}

double Fbm(uint64_t seed, const Vector3d& p, int octaves) {
  double sum = 0.0, amp = 1.0, norm = 0.0;
  Vector3d q = p;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * ValueNoise(seed + 0x1000 * static_cast<uint64_t>(o), q);
    norm += amp;
    amp *= 0.5;
    q *= 2.03;  // not exactly 2 so lattice lines of octaves do not align
  }
  return sum / norm;
}

Vector3d TableTopAlbedo(uint64_t seed, const Vector2d& xy) {
  // Mottled warm-grey base.
  const Vector3d p(xy.x(), xy.y(), 0.0);
  const double m = Fbm(seed ^ 0x7AB1E, p * 12.0, 4);
  Vector3d colour = Lerp(Vector3d(0.42, 0.36, 0.30), Vector3d(0.72, 0.66, 0.56), m);
  // Two scales of chips: large sparse ones and dense small ones.
  Vector3d chip;
  double cover = Chips(seed ^ 0xC41B5, xy, 0.045, 0.55, &chip);
  colour = Lerp(colour, chip, cover);
  cover = Chips(seed ^ 0x5A11, xy, 0.016, 0.6, &chip);
  colour = Lerp(colour, chip, cover * 0.9);
  // Fine grain.
  colour *= 0.85 + 0.3 * ValueNoise(seed ^ 0x6A1, p * 160.0);
  return colour;
}

Vector3d TableSideAlbedo(uint64_t seed, const Vector3d& p) {
  const double g = Fbm(seed ^ 0x51DE, Vector3d(p.x() * 3.0, p.y() * 3.0, p.z() * 40.0), 4);
  return Lerp(Vector3d(0.18, 0.11, 0.06), Vector3d(0.40, 0.26, 0.14), g);
}

Vector3d FloorAlbedo(uint64_t seed, const Vector2d& xy) {
  // Planks 0.18 m wide along x, of random length, staggered per row.
  const double width = 0.18;
  const int64_t row = static_cast<int64_t>(std::floor(xy.y() / width));
  const double offset = HashUnit(seed, 11, LatticeKey(row)) * 1.5;
  const double len = 0.9 + 0.6 * HashUnit(seed, 12, LatticeKey(row));
  const int64_t col = static_cast<int64_t>(std::floor((xy.x() + offset) / len));
  const uint64_t plank = HashKeys(seed, 13, LatticeKey(row), LatticeKey(col));
  const double tone = UnitFromBits(plank);
  Vector3d base = Lerp(Vector3d(0.30, 0.18, 0.09), Vector3d(0.62, 0.44, 0.26), tone);
  // Grain: stretched noise along the plank, distinct per plank.
  const Vector3d q(xy.x() * 4.0, xy.y() * 60.0, static_cast<double>(plank % 997));
  const double grain = Fbm(seed ^ 0xF100, q, 4);
  base *= 0.7 + 0.6 * grain;
  // Knots and specks.
  Vector3d speck;
  const double cover = Chips(seed ^ 0x5EC, xy, 0.09, 0.35, &speck);
  base = Lerp(base, base * 0.35, cover);
  // Dark seams between planks.
  const double fy = xy.y() / width - std::floor(xy.y() / width);
  const double fx = (xy.x() + offset) / len - std::floor((xy.x() + offset) / len);
  const double seam = std::min(std::min(fy, 1.0 - fy) * width, std::min(fx, 1.0 - fx) * len);
  if (seam < 0.004) base *= 0.3;
  return base;
}

Vector3d WallAlbedo(uint64_t seed, int face, const Vector3d& p) {
  // (u, v) on the face: horizontal coordinate along the wall, height.
  Vector2d uv;
  if (face == 1) uv = p.head<2>();
  else if (face == 2 || face == 3) uv = Vector2d(p.y(), p.z());
  else uv = Vector2d(p.x(), p.z());
  const uint64_t fseed = seed ^ (0xFACE0000ull + static_cast<uint64_t>(face));
  const Vector3d q(uv.x(), uv.y(), 0.0);
  // Large soft colour fields and medium-scale plaster.
  const double a = Fbm(fseed, q * 1.3, 3);
  const double b = Fbm(fseed ^ 0xB, q * 9.0, 4);
  Vector3d colour = Lerp(Vector3d(0.55, 0.62, 0.58), Vector3d(0.80, 0.72, 0.60), a);
  colour *= 0.65 + 0.6 * b;
  // Scattered prints (rounded blobs of palette colours), three scales.
  Vector3d chip;
  double cover = Chips(fseed ^ 0x1, uv, 0.35, 0.5, &chip);
  colour = Lerp(colour, chip, cover * 0.85);
  cover = Chips(fseed ^ 0x2, uv, 0.12, 0.45, &chip);
  colour = Lerp(colour, chip, cover * 0.8);
  cover = Chips(fseed ^ 0x3, uv, 0.05, 0.4, &chip);
  colour = Lerp(colour, chip * 0.6, cover * 0.7);
  return colour;
}

Vector3d ObjectAlbedo(uint64_t seed, const SceneObject& object, const Vector3d& p) {
  const Vector3d first = ColourAlbedo(object.colour);
  const Vector3d second = PatternSecondAlbedo(object.colour);
  const double s = object.pattern_scale;
  double mix = 0.0;  // 1 = second colour
  switch (object.pattern) {
    case Pattern::kPlain: break;
    case Pattern::kStriped: {
      // Horizontal bands: the same on every side, so stripes read from any view.
      const double f = p.z() / s - std::floor(p.z() / s);
      mix = f < 0.5 ? 1.0 : 0.0;
      break;
    }
    case Pattern::kCheckered: {
      const int64_t ix = static_cast<int64_t>(std::floor(p.x() / s));
      const int64_t iy = static_cast<int64_t>(std::floor(p.y() / s));
      const int64_t iz = static_cast<int64_t>(std::floor(p.z() / s));
      mix = ((ix + iy + iz) & 1) ? 1.0 : 0.0;
      break;
    }
    case Pattern::kDotted: {
      // Dots at the points of a 3D grid: discs where the surface passes near.
      const Vector3d cell = (p / s).array().floor();
      const Vector3d centre = (cell.array() + 0.5).matrix() * s;
      mix = (p - centre).norm() < 0.3 * s ? 1.0 : 0.0;
      break;
    }
  }
  Vector3d colour = Lerp(first, second, mix);
  const double mottle = Fbm(seed ^ HashString(object.id), p * 60.0, 2);
  return colour * (0.9 + 0.2 * mottle);
}

}  // namespace carf::synth
