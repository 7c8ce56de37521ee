// File helpers with the workspace's durability rule: every file is written to
// a temporary name in the same folder and renamed into place, so a killed
// process leaves either the previous file or the new one, never a half.
#pragma once

#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace carf {

namespace fs = std::filesystem;

// Writes `data` to `path` atomically (temp file + fsync + rename).
void WriteFileAtomic(const fs::path& path, std::string_view data);

// Reads a whole file; throws InputError naming the file when unreadable.
std::string ReadFile(const fs::path& path);

// Reads and parses a JSON file; InputError naming the file when unreadable or
// not valid JSON ("F: not valid JSON: ...").
nlohmann::json ReadJsonFile(const fs::path& path);

// An output stream to a temporary file next to `path`. Commit() flushes,
// fsyncs and renames it over `path`; destroying it uncommitted removes the
// temporary, leaving `path` untouched.
class AtomicOutputFile {
 public:
  explicit AtomicOutputFile(fs::path path, bool binary = true);
  ~AtomicOutputFile();
  AtomicOutputFile(const AtomicOutputFile&) = delete;
  AtomicOutputFile& operator=(const AtomicOutputFile&) = delete;

  std::ostream& stream() { return stream_; }
  void Commit();
  const fs::path& temp_path() const { return temp_path_; }

 private:
  fs::path path_;
  fs::path temp_path_;
  std::ofstream stream_;
  bool committed_ = false;
};

// A unique temporary name beside `path` (same folder, so rename is atomic).
fs::path TempSiblingPath(const fs::path& path);

// Moves the directory `staged` to `target`, replacing an existing `target`:
// the old one is renamed aside first and removed only after the new one is in
// place. Both must be on the same filesystem.
void ReplaceDirectory(const fs::path& staged, const fs::path& target);

// Hard-links `src` to `dst`, copying when linking is impossible.
void LinkOrCopyFile(const fs::path& src, const fs::path& dst);

// A CSV field: quoted (with doubled quotes) when it holds a comma, a quote or a newline.
std::string CsvField(const std::string& s);

// The number after the last comma of the last non-empty line of a CSV text
// (a training log's running seconds, continued after --resume); 0 when there
// is none or it does not parse (a damaged log only loses the offset).
double LastCsvNumber(const std::string& rows);

// Lower-case file extension without the dot ("JPG" -> "jpg").
std::string LowerExtension(const fs::path& path);

// True for the image formats the toolkit reads (jpg, jpeg, png, tif, tiff, bmp, ppm, pgm).
bool HasImageExtension(const fs::path& path);

// Image files under `dir` (recursively), as paths relative to `dir`, sorted.
std::vector<fs::path> ListImageFiles(const fs::path& dir);

}  // namespace carf
