// Running the `colmap` executable headless (the only place in the toolkit
// that does). Output (stdout + stderr) is streamed line by line to a callback
// so stages can turn COLMAP's progress into ours.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace carf::colmap {

namespace fs = std::filesystem;

struct ColmapRunResult {
  int exit_code = 0;                    // process exit status (128+signal when killed)
  std::vector<std::string> tail;        // last lines of output, for error messages
};

class ColmapCli {
 public:
  // `binary`: path or name on PATH; empty = $CARF_COLMAP or "colmap".
  explicit ColmapCli(std::string binary = "");

  // Throws Error when the binary cannot be found or run.
  std::string Version() const;
  const std::string& binary() const { return binary_; }

  // Runs `colmap <command> <args...>` with QT_QPA_PLATFORM=offscreen, calling
  // on_line for every output line. Does not throw on a non-zero exit.
  ColmapRunResult Run(const std::string& command, const std::vector<std::string>& args,
                      const std::function<void(const std::string&)>& on_line = {}) const;

  // Like Run, but throws Error("colmap <command> failed (exit N): <last line>")
  // on a non-zero exit.
  void RunChecked(const std::string& command, const std::vector<std::string>& args,
                  const std::function<void(const std::string&)>& on_line = {}) const;

 private:
  std::string binary_;
};

// Parses COLMAP progress lines: "Processed file [3/11]", "Matching block [1/2, 2/2]",
// "Matching image [4/20]", "Undistorting image [5/11]". Returns false when the
// line is not a progress line.
bool ParseColmapProgress(const std::string& line, int* done, int* total);

}  // namespace carf::colmap
