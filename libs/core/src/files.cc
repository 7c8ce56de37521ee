#include "carf/core/files.h"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <random>
#include <sstream>

#include "carf/core/error.h"
#include "carf/core/kill_point.h"

namespace carf {
namespace {

void FsyncPath(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

}  // namespace

fs::path TempSiblingPath(const fs::path& path) {
  static std::atomic<uint64_t> counter{0};
  static const uint64_t salt = std::random_device{}();
  return path.parent_path() /
         fmt::format(".{}.tmp.{}.{:x}.{}", path.filename().string(), ::getpid(), salt,
                     counter.fetch_add(1));
}

// Why a stream write failed: the stream keeps no error code, so the
// filesystem is asked (no space left), else errno when it names a write
// failure (it may be stale otherwise).
static std::string WriteFailureReason(const fs::path& path, int err) {
  struct statvfs st {};
  if (::statvfs(path.parent_path().c_str(), &st) == 0 && st.f_bavail == 0) return std::strerror(ENOSPC);
  if (err == ENOSPC || err == EDQUOT || err == EIO || err == EFBIG || err == EROFS) return std::strerror(err);
  return "write failed (disk full?)";
}

AtomicOutputFile::AtomicOutputFile(fs::path path, bool binary)
    : path_(std::move(path)), temp_path_(TempSiblingPath(path_)) {
  std::error_code ec;
  if (!path_.parent_path().empty()) fs::create_directories(path_.parent_path(), ec);
  stream_.open(temp_path_, binary ? std::ios::binary | std::ios::out : std::ios::out);
  if (!stream_) ThrowError("cannot write {}: {}", path_.string(), std::strerror(errno));
}

AtomicOutputFile::~AtomicOutputFile() {
  if (!committed_) {
    stream_.close();
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
}

void AtomicOutputFile::Commit() {
  if (committed_) return;
  stream_.flush();
  stream_.flush();
  const bool ok = static_cast<bool>(stream_);
  const int err = errno;
  stream_.close();
  if (!ok) {
    std::error_code ec;
    fs::remove(temp_path_, ec);
    ThrowError("cannot write {}: {}", path_.string(), WriteFailureReason(path_, err));
  }
  FsyncPath(temp_path_);
  KillPoint("write.rename");
  std::error_code ec;
  fs::rename(temp_path_, path_, ec);
  if (ec) {
    fs::remove(temp_path_, ec);
    ThrowError("cannot move {} into place: {}", path_.string(), ec.message());
  }
  committed_ = true;
}

void WriteFileAtomic(const fs::path& path, std::string_view data) {
  AtomicOutputFile file(path);
  file.stream().write(data.data(), static_cast<std::streamsize>(data.size()));
  file.Commit();
}

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInput("cannot read {}: {}", path.string(), std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) ThrowInput("cannot read {}", path.string());
  return ss.str();
}

nlohmann::json ReadJsonFile(const fs::path& path) {
  const std::string text = ReadFile(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    ThrowInput("{}: not valid JSON: {}", path.string(), e.what());
  }
}

void ReplaceDirectory(const fs::path& staged, const fs::path& target) {
  std::error_code ec;
  if (!target.parent_path().empty()) fs::create_directories(target.parent_path(), ec);
  fs::path aside;
  if (fs::exists(fs::symlink_status(target))) {
    aside = TempSiblingPath(target);
    fs::rename(target, aside, ec);
    if (ec) ThrowError("cannot move aside {}: {}", target.string(), ec.message());
  }
  fs::rename(staged, target, ec);
  if (ec) {
    if (!aside.empty()) fs::rename(aside, target);  // restore the previous state
    ThrowError("cannot move {} into place: {}", target.string(), ec.message());
  }
  if (!aside.empty()) fs::remove_all(aside, ec);
}

void LinkOrCopyFile(const fs::path& src, const fs::path& dst) {
  std::error_code ec;
  fs::create_directories(dst.parent_path(), ec);
  fs::create_hard_link(src, dst, ec);
  if (!ec) return;
  fs::copy_file(src, dst, fs::copy_options::overwrite_existing, ec);
  if (ec) ThrowError("cannot copy {} to {}: {}", src.string(), dst.string(), ec.message());
  // Copies of read-only inputs should stay writable for later clean-up.
  fs::permissions(dst, fs::perms::owner_read | fs::perms::owner_write, fs::perm_options::add, ec);
}

std::string LowerExtension(const fs::path& path) {
  std::string ext = path.extension().string();
  if (!ext.empty() && ext[0] == '.') ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

bool HasImageExtension(const fs::path& path) {
  static const char* kExts[] = {"jpg", "jpeg", "png", "tif", "tiff", "bmp", "ppm", "pgm"};
  const std::string ext = LowerExtension(path);
  return std::any_of(std::begin(kExts), std::end(kExts), [&](const char* e) { return ext == e; });
}

std::vector<fs::path> ListImageFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  // An entry whose type cannot be read (a permission, a file removed while
  // listing) is no image: the error-code forms, as the throwing ones would
  // end the listing with a filesystem error.
  for (auto it = fs::recursive_directory_iterator(dir, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const fs::path name = it->path().filename();
    std::error_code type_ec;
    if (!name.empty() && name.string()[0] == '.') {
      if (it->is_directory(type_ec)) it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file(type_ec) && HasImageExtension(it->path())) {
      files.push_back(fs::relative(it->path(), dir));
    }
  }
  if (ec) ThrowInput("cannot list {}: {}", dir.string(), ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

double LastCsvNumber(const std::string& rows) {
  const size_t end = rows.find_last_not_of('\n');
  if (end == std::string::npos) return 0;
  const size_t comma = rows.rfind(',', end);
  const size_t line = rows.rfind('\n', end);
  if (comma == std::string::npos || (line != std::string::npos && comma < line)) return 0;
  try {
    return std::stod(rows.substr(comma + 1, end - comma));
  } catch (const std::exception&) {
    return 0;
  }
}

}  // namespace carf
