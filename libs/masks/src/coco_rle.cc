#include "carf/masks/coco_rle.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "carf/core/error.h"

namespace carf::masks {

MaskImage DecodeRleCounts(const std::vector<uint64_t>& counts, int height, int width, const std::string& source) {
  if (height <= 0 || width <= 0) ThrowInput("{}: RLE size must be positive, got [{}, {}]", source, height, width);
  const uint64_t total = static_cast<uint64_t>(height) * static_cast<uint64_t>(width);
  MaskImage m(width, height);
  uint64_t pos = 0;
  bool value = false;
  for (uint64_t run : counts) {
    if (run > total - pos) {
      ThrowInput("{}: RLE counts cover more than {}x{} = {} pixels", source, height, width, total);
    }
    if (value) {
      // Column-major runs: index i is pixel (i / h, i % h).
      for (uint64_t i = pos; i < pos + run; ++i) {
        m.at(static_cast<int>(i / height), static_cast<int>(i % height)) = 255;
      }
    }
    pos += run;
    value = !value;
  }
  if (pos != total) {
    ThrowInput("{}: RLE counts cover {} pixels, the size [{}, {}] needs {}", source, pos, height, width, total);
  }
  return m;
}

std::vector<uint64_t> EncodeRleCounts(const MaskImage& mask) {
  std::vector<uint64_t> counts;
  bool value = false;
  uint64_t run = 0;
  for (int x = 0; x < mask.width; ++x) {
    for (int y = 0; y < mask.height; ++y) {
      const bool v = mask.at(x, y) >= kMaskThreshold;
      if (v != value) {
        counts.push_back(run);
        run = 0;
        value = v;
      }
      ++run;
    }
  }
  counts.push_back(run);
  return counts;
}

std::vector<uint64_t> DecompressRleString(const std::string& s, const std::string& source) {
  std::vector<int64_t> counts;
  size_t p = 0;
  while (p < s.size()) {
    int64_t x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      if (p >= s.size()) ThrowInput("{}: truncated RLE string", source);
      const int c = static_cast<unsigned char>(s[p]) - 48;
      if (c < 0 || c > 63) ThrowInput("{}: invalid character '{}' in RLE string", source, s[p]);
      if (k >= 12) ThrowInput("{}: RLE count too long", source);
      x |= static_cast<int64_t>(c & 0x1f) << (5 * k);
      more = (c & 0x20) != 0;
      ++p;
      ++k;
      if (!more && (c & 0x10)) x |= -(static_cast<int64_t>(1) << (5 * k));  // sign extension
    }
    if (counts.size() > 2) x += counts[counts.size() - 2];
    counts.push_back(x);
  }
  std::vector<uint64_t> out;
  out.reserve(counts.size());
  for (int64_t c : counts) {
    if (c < 0) ThrowInput("{}: negative run length in RLE string", source);
    out.push_back(static_cast<uint64_t>(c));
  }
  return out;
}

std::string CompressRleCounts(const std::vector<uint64_t>& counts) {
  std::string s;
  for (size_t i = 0; i < counts.size(); ++i) {
    int64_t x = static_cast<int64_t>(counts[i]);
    if (i > 2) x -= static_cast<int64_t>(counts[i - 2]);
    bool more = true;
    while (more) {
      int64_t c = x & 0x1f;
      x >>= 5;  // arithmetic shift, as in maskApi.c
      more = (c & 0x10) ? x != -1 : x != 0;
      if (more) c |= 0x20;
      s.push_back(static_cast<char>(c + 48));
    }
  }
  return s;
}

MaskImage RasterizePolygons(const std::vector<std::vector<double>>& polygons, int height, int width,
                            const std::string& source) {
  if (height <= 0 || width <= 0) ThrowInput("{}: polygon needs a positive image size", source);
  constexpr int kShift = 8;
  constexpr double kScale = 1 << kShift;
  std::vector<std::vector<cv::Point>> rings;
  for (const auto& poly : polygons) {
    if (poly.size() < 6 || poly.size() % 2 != 0) {
      ThrowInput("{}: a polygon needs an even number of at least 6 coordinates, got {}", source, poly.size());
    }
    std::vector<cv::Point> ring;
    for (size_t i = 0; i < poly.size(); i += 2) {
      if (!std::isfinite(poly[i]) || !std::isfinite(poly[i + 1]) || std::abs(poly[i]) > 1e6 ||
          std::abs(poly[i + 1]) > 1e6) {
        ThrowInput("{}: polygon coordinate out of range", source);
      }
      // fillPoly puts integer coordinates on pixel centres; COCO puts them on corners.
      ring.emplace_back(static_cast<int>(std::lround((poly[i] - 0.5) * kScale)),
                        static_cast<int>(std::lround((poly[i + 1] - 0.5) * kScale)));
    }
    rings.push_back(std::move(ring));
  }
  cv::Mat m = cv::Mat::zeros(height, width, CV_8UC1);
  if (!rings.empty()) cv::fillPoly(m, rings, cv::Scalar(255), cv::LINE_8, kShift);
  MaskImage out(width, height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) out.at(x, y) = m.at<uint8_t>(y, x);
  }
  return out;
}

std::pair<int, int> CocoSegmentationSize(const nlohmann::json& seg) {
  if (seg.is_object() && seg.contains("size") && seg["size"].is_array() && seg["size"].size() == 2 &&
      seg["size"][0].is_number_integer() && seg["size"][1].is_number_integer()) {
    return {seg["size"][0].get<int>(), seg["size"][1].get<int>()};
  }
  return {0, 0};
}

MaskImage DecodeCocoSegmentation(const nlohmann::json& seg, int height, int width, const std::string& source) {
  if (seg.is_object()) {
    const auto [h, w] = CocoSegmentationSize(seg);
    if (h <= 0 || w <= 0) ThrowInput("{}: RLE segmentation needs \"size\": [height, width]", source);
    if (!seg.contains("counts")) ThrowInput("{}: RLE segmentation without \"counts\"", source);
    const auto& counts = seg["counts"];
    if (counts.is_string()) return DecodeRleCounts(DecompressRleString(counts.get<std::string>(), source), h, w, source);
    if (counts.is_array()) {
      std::vector<uint64_t> c;
      for (const auto& v : counts) {
        if (!v.is_number_integer() || v.get<int64_t>() < 0) ThrowInput("{}: RLE counts must be non-negative integers", source);
        c.push_back(v.get<uint64_t>());
      }
      return DecodeRleCounts(c, h, w, source);
    }
    ThrowInput("{}: RLE \"counts\" must be a string or a list of integers", source);
  }
  if (seg.is_array()) {
    std::vector<std::vector<double>> polys;
    for (const auto& ring : seg) {
      if (!ring.is_array()) ThrowInput("{}: polygon segmentation must be a list of coordinate lists", source);
      std::vector<double> coords;
      for (const auto& v : ring) {
        if (!v.is_number()) ThrowInput("{}: polygon coordinates must be numbers", source);
        coords.push_back(v.get<double>());
      }
      polys.push_back(std::move(coords));
    }
    if (polys.empty()) ThrowInput("{}: empty polygon list", source);
    return RasterizePolygons(polys, height, width, source);
  }
  ThrowInput("{}: segmentation must be an RLE object or a polygon list", source);
}

}  // namespace carf::masks
