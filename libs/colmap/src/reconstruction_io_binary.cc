// COLMAP's binary model files (.bin). The text format and the folder
// functions are in reconstruction_io.cc.
#include <algorithm>
#include <cstddef>
#include <cstring>
#include <istream>
#include <limits>
#include <ostream>
#include <type_traits>
#include <vector>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"

namespace carf::colmap {
namespace {

// COLMAP writes little-endian; the toolkit targets little-endian hosts.
static_assert(sizeof(double) == 8, "COLMAP binary files store IEEE doubles");

// Sizes in the file (not in memory), used to bound reservations.
constexpr uint64_t kPoint2DBytes = 2 * sizeof(double) + sizeof(uint64_t);
constexpr uint64_t kTrackElementBytes = sizeof(image_t) + sizeof(point2D_t);

// A track is stored exactly as TrackElement lies in memory, so whole tracks
// are copied at once.
static_assert(std::is_trivially_copyable_v<TrackElement> && sizeof(TrackElement) == kTrackElementBytes &&
                  offsetof(TrackElement, image_id) == 0 && offsetof(TrackElement, point2D_idx) == sizeof(image_t),
              "TrackElement must match COLMAP's (image_id, point2D_idx) record");

// Reads a binary stream through one fixed buffer, refilled a chunk at a time:
// a stream call per field costs more in call overhead than the parsing
// (measured in docs/colmap.md); here a field costs a bounds check and a
// memcpy, and memory stays at one chunk whatever the file's size.
class ByteReader {
 public:
  explicit ByteReader(std::istream& in) : in_(in), buf_(kChunk) {
    // The stream's length, when it can be measured, caps every reservation a
    // count in the file asks for: a damaged count cannot describe more
    // elements than there are bytes left.
    if (!in.good()) return;  // the first read reports it
    const auto here = in.tellg();
    if (here == std::istream::pos_type(-1)) {
      in.clear();
      return;
    }
    if (in.seekg(0, std::ios::end)) {
      const auto end = in.tellg();
      if (end != std::istream::pos_type(-1) && end >= here) stream_left_ = static_cast<uint64_t>(end - here);
    }
    in.clear();
    in.seekg(here);
  }

  template <typename T>
  T Read(const char* what) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (end_ - pos_ < sizeof(T) && !Refill(sizeof(T))) ThrowInput("truncated data while reading {}", what);
    T value;
    std::memcpy(&value, buf_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }

  // Copies `n` bytes of any size (across refills).
  void Copy(void* dst, uint64_t n, const char* what) {
    auto* out = static_cast<char*>(dst);
    while (n > 0) {
      if (pos_ == end_ && !Refill(1)) ThrowInput("truncated data while reading {}", what);
      const size_t k = static_cast<size_t>(std::min<uint64_t>(n, end_ - pos_));
      std::memcpy(out, buf_.data() + pos_, k);
      pos_ += k;
      out += k;
      n -= k;
    }
  }

  // A NUL-terminated image name, the terminator consumed. The rules (and the
  // errors) are the per-character reader's: at most 4096 bytes before the NUL.
  std::string ReadName() {
    constexpr size_t kMaxName = 4096;
    Refill(kMaxName + 1);
    const size_t window = std::min(kMaxName + 1, end_ - pos_);
    const char* begin = buf_.data() + pos_;
    const void* nul = std::memchr(begin, '\0', window);
    if (!nul) {
      if (window > kMaxName) ThrowInput("image name longer than 4096 bytes (corrupt file?)");
      ThrowInput("truncated data while reading an image name");
    }
    const size_t len = static_cast<size_t>(static_cast<const char*>(nul) - begin);
    pos_ += len + 1;
    return std::string(begin, len);
  }

  // At most `count`, and no more elements of `bytes_each` than the rest of
  // the stream can hold (1 MiB worth when its length is unknown): what a
  // declared count may allocate before the data confirms it.
  size_t MaxElements(uint64_t count, uint64_t bytes_each) const {
    const uint64_t left = stream_left_ == kUnknown ? kChunk : stream_left_ + (end_ - pos_);
    return static_cast<size_t>(std::min(count, left / bytes_each));
  }

  bool AtEnd() { return pos_ == end_ && !Refill(1); }

 private:
  static constexpr size_t kChunk = size_t{1} << 20;
  static constexpr uint64_t kUnknown = std::numeric_limits<uint64_t>::max();

  // Makes at least `need` (<= kChunk) bytes contiguous at the cursor, or all
  // the stream has left; true when `need` bytes are there.
  bool Refill(size_t need) {
    if (end_ - pos_ >= need) return true;
    std::memmove(buf_.data(), buf_.data() + pos_, end_ - pos_);
    end_ -= pos_;
    pos_ = 0;
    while (end_ < need && !eof_) {
      in_.read(buf_.data() + end_, static_cast<std::streamsize>(buf_.size() - end_));
      const auto got = static_cast<size_t>(in_.gcount());
      if (got == 0) eof_ = true;
      end_ += got;
      if (stream_left_ != kUnknown) stream_left_ -= std::min<uint64_t>(stream_left_, got);
    }
    return end_ - pos_ >= need;
  }

  std::istream& in_;
  std::vector<char> buf_;
  size_t pos_ = 0, end_ = 0;
  bool eof_ = false;
  uint64_t stream_left_ = kUnknown;  // bytes not yet in buf_
};

// COLMAP writes ids in ascending order, so the end is the right hint and each
// insertion is constant time; a hint that is wrong (ids out of order) costs a
// normal search and gives the same map. False when the id was already there.
template <typename Map, typename Value>
bool InsertInOrder(Map& map, typename Map::key_type id, Value&& value) {
  const size_t before = map.size();
  map.emplace_hint(map.end(), id, std::forward<Value>(value));
  return map.size() != before;
}

template <typename T>
void WriteBinary(std::ostream& out, T value) {
  out.write(reinterpret_cast<const char*>(&value), sizeof(T));
}

// The counts fix where a binary file's data ends: bytes left over are damage
// (or a file of another kind), never padding.
void RequireEnd(ByteReader& in, uint64_t count, const char* what) {
  if (!in.AtEnd()) {
    ThrowInput("data continues after the {} {} the file's count declares (damaged file)", count, what);
  }
}

}  // namespace

std::map<camera_t, Camera> ReadCamerasBinary(std::istream& stream) {
  ByteReader in(stream);
  std::map<camera_t, Camera> cameras;
  const auto n = in.Read<uint64_t>("the camera count");
  for (uint64_t i = 0; i < n; ++i) {
    Camera c;
    c.camera_id = in.Read<uint32_t>("a camera id");
    const int model = in.Read<int32_t>("a camera model id");
    if (!IsValidCameraModelId(model)) ThrowInput("camera {} has unknown model id {}", c.camera_id, model);
    c.model_id = static_cast<CameraModelId>(model);
    c.width = in.Read<uint64_t>("a camera width");
    c.height = in.Read<uint64_t>("a camera height");
    c.params.resize(CameraModelNumParams(c.model_id));
    for (double& p : c.params) p = in.Read<double>("camera parameters");
    const camera_t id = c.camera_id;
    if (!InsertInOrder(cameras, id, std::move(c))) ThrowInput("duplicate camera id {}", id);
  }
  RequireEnd(in, n, "cameras");
  return cameras;
}

std::map<image_t, Image> ReadImagesBinary(std::istream& stream) {
  ByteReader in(stream);
  std::map<image_t, Image> images;
  const auto n = in.Read<uint64_t>("the image count");
  for (uint64_t i = 0; i < n; ++i) {
    Image im;
    im.image_id = in.Read<uint32_t>("an image id");
    double q[4], t[3];
    for (double& v : q) v = in.Read<double>("an image rotation");
    for (double& v : t) v = in.Read<double>("an image translation");
    im.cam_from_world_rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    im.cam_from_world_translation = Eigen::Vector3d(t[0], t[1], t[2]);
    im.camera_id = in.Read<uint32_t>("an image's camera id");
    im.name = in.ReadName();
    const auto num_points = in.Read<uint64_t>("an image's point count");
    im.points2D.reserve(in.MaxElements(num_points, kPoint2DBytes));
    for (uint64_t k = 0; k < num_points; ++k) {
      Point2D& p = im.points2D.emplace_back();
      p.xy.x() = in.Read<double>("2D points");
      p.xy.y() = in.Read<double>("2D points");
      p.point3D_id = in.Read<uint64_t>("2D points");
    }
    const image_t id = im.image_id;
    if (!InsertInOrder(images, id, std::move(im))) ThrowInput("duplicate image id");
  }
  RequireEnd(in, n, "images");
  return images;
}

std::map<point3D_t, Point3D> ReadPoints3DBinary(std::istream& stream) {
  ByteReader in(stream);
  std::map<point3D_t, Point3D> points;
  const auto n = in.Read<uint64_t>("the point count");
  for (uint64_t i = 0; i < n; ++i) {
    const auto id = in.Read<uint64_t>("a point id");
    Point3D p;
    for (int k = 0; k < 3; ++k) p.xyz[k] = in.Read<double>("point coordinates");
    for (int k = 0; k < 3; ++k) p.rgb[k] = in.Read<uint8_t>("point colours");
    p.error = in.Read<double>("a point error");
    const auto len = in.Read<uint64_t>("a track length");
    // Grown only as far as the bytes left allow (all at once in a sound
    // file), so a damaged length fails at the end of the data, not in malloc.
    for (uint64_t done = 0; done < len;) {
      const size_t step = std::max<size_t>(1, in.MaxElements(len - done, kTrackElementBytes));
      p.track.resize(done + step);
      in.Copy(p.track.data() + done, step * kTrackElementBytes, "a track");
      done += step;
    }
    if (!InsertInOrder(points, id, std::move(p))) ThrowInput("duplicate 3D point id {}", id);
  }
  RequireEnd(in, n, "points");
  return points;
}

void WriteCamerasBinary(const std::map<camera_t, Camera>& cameras, std::ostream& out) {
  WriteBinary<uint64_t>(out, cameras.size());
  for (const auto& [id, c] : cameras) {
    WriteBinary<uint32_t>(out, id);
    WriteBinary<int32_t>(out, static_cast<int32_t>(c.model_id));
    WriteBinary<uint64_t>(out, c.width);
    WriteBinary<uint64_t>(out, c.height);
    for (double p : c.params) WriteBinary<double>(out, p);
  }
}

void WriteImagesBinary(const std::map<image_t, Image>& images, std::ostream& out) {
  WriteBinary<uint64_t>(out, images.size());
  for (const auto& [id, im] : images) {
    WriteBinary<uint32_t>(out, id);
    const auto& q = im.cam_from_world_rotation;
    for (double v : {q.w(), q.x(), q.y(), q.z()}) WriteBinary<double>(out, v);
    for (int k = 0; k < 3; ++k) WriteBinary<double>(out, im.cam_from_world_translation[k]);
    WriteBinary<uint32_t>(out, im.camera_id);
    out.write(im.name.c_str(), static_cast<std::streamsize>(im.name.size() + 1));
    WriteBinary<uint64_t>(out, im.points2D.size());
    for (const auto& p : im.points2D) {
      WriteBinary<double>(out, p.xy.x());
      WriteBinary<double>(out, p.xy.y());
      WriteBinary<uint64_t>(out, p.point3D_id);
    }
  }
}

void WritePoints3DBinary(const std::map<point3D_t, Point3D>& points, std::ostream& out) {
  WriteBinary<uint64_t>(out, points.size());
  for (const auto& [id, p] : points) {
    WriteBinary<uint64_t>(out, id);
    for (int k = 0; k < 3; ++k) WriteBinary<double>(out, p.xyz[k]);
    for (int k = 0; k < 3; ++k) WriteBinary<uint8_t>(out, p.rgb[k]);
    WriteBinary<double>(out, p.error);
    WriteBinary<uint64_t>(out, p.track.size());
    for (const auto& el : p.track) {
      WriteBinary<uint32_t>(out, el.image_id);
      WriteBinary<uint32_t>(out, el.point2D_idx);
    }
  }
}

}  // namespace carf::colmap
