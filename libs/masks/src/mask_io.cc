#include "carf/masks/mask_io.h"

#include <algorithm>
#include <cctype>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::masks {

namespace {

LoadedMask Normalise(const cv::Mat& raw, const std::string& source, bool lossy) {
  if (raw.empty()) ThrowInput("{}: not a readable image (corrupt or unsupported format)", source);
  cv::Mat grey;
  if (raw.channels() == 1) {
    grey = raw;
  } else if (raw.channels() == 3 || raw.channels() == 4) {
    std::vector<cv::Mat> ch;
    cv::split(raw, ch);
    grey = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  } else {
    ThrowInput("{}: unsupported mask with {} channels", source, raw.channels());
  }
  double min_v = 0, max_v = 0;
  cv::minMaxLoc(grey, &min_v, &max_v);
  cv::Mat grey8;
  if (grey.depth() == CV_8U) {
    grey8 = grey;
    if (max_v == 1.0) grey8 = grey * 255;
  } else if (grey.depth() == CV_16U) {
    if (max_v <= 1.0) grey.convertTo(grey8, CV_8U, 255.0);
    else grey.convertTo(grey8, CV_8U, 1.0 / 257.0);
  } else {
    ThrowInput("{}: unsupported mask pixel type (8- or 16-bit integers only)", source);
  }
  LoadedMask out;
  out.mask = MaskImage(grey8.cols, grey8.rows);
  for (int y = 0; y < grey8.rows; ++y) {
    const uint8_t* row = grey8.ptr<uint8_t>(y);
    std::copy(row, row + grey8.cols, out.mask.pixels.begin() + static_cast<size_t>(y) * grey8.cols);
  }
  if (lossy) {
    for (uint8_t& v : out.mask.pixels) {
      if (v != 0 && v != 255) out.thresholded = true;
      v = v >= kMaskThreshold ? 255 : 0;
    }
  }
  return out;
}

// Structural checks before decoding, so truncated or garbled files are
// reported by us (one line) instead of by the codec libraries on stderr.
void CheckContainer(const std::vector<uint8_t>& b, const std::string& source) {
  static const uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() >= 8 && std::equal(kPng, kPng + 8, b.begin())) {
    size_t p = 8;
    while (true) {
      if (p + 12 > b.size()) ThrowInput("{}: truncated PNG (no IEND chunk)", source);
      const uint32_t len = (uint32_t(b[p]) << 24) | (uint32_t(b[p + 1]) << 16) | (uint32_t(b[p + 2]) << 8) | b[p + 3];
      const std::string type(b.begin() + static_cast<long>(p + 4), b.begin() + static_cast<long>(p + 8));
      for (char c : type) {
        if (!std::isalpha(static_cast<unsigned char>(c))) ThrowInput("{}: corrupt PNG (bad chunk type)", source);
      }
      if (len > b.size() - p - 12) ThrowInput("{}: truncated PNG (chunk {} runs past the end)", source, type);
      p += 12 + static_cast<size_t>(len);
      if (type == "IEND") return;
    }
  }
  if (b.size() >= 2 && b[0] == 0xFF && b[1] == 0xD8) {
    if (b.size() < 4 || b[b.size() - 2] != 0xFF || b[b.size() - 1] != 0xD9) {
      ThrowInput("{}: truncated JPEG (no end-of-image marker)", source);
    }
  }
}

}  // namespace

bool IsLossyMaskFormat(const std::filesystem::path& path) {
  const std::string ext = LowerExtension(path);
  return ext == "jpg" || ext == "jpeg";
}

LoadedMask ReadMaskFile(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) ThrowInput("{}: mask file not found", path.string());
  const std::string bytes = ReadFile(path);
  std::vector<uint8_t> buf(bytes.begin(), bytes.end());
  return DecodeMask(buf, path.string(), IsLossyMaskFormat(path));
}

LoadedMask DecodeMask(const std::vector<uint8_t>& bytes, const std::string& source, bool lossy) {
  if (bytes.empty()) ThrowInput("{}: empty file, not an image", source);
  CheckContainer(bytes, source);
  cv::Mat raw;
  try {
    raw = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    raw = cv::Mat();
  }
  return Normalise(raw, source, lossy);
}

void WriteMaskPng(const MaskImage& mask, const std::filesystem::path& path) {
  const cv::Mat m(mask.height, mask.width, CV_8UC1, const_cast<uint8_t*>(mask.pixels.data()));
  std::vector<uint8_t> buf;
  if (!cv::imencode(".png", m, buf)) ThrowError("cannot encode mask {}", path.string());
  WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

}  // namespace carf::masks
