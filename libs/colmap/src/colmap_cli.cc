#include "carf/colmap/colmap_cli.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <regex>

#include "carf/core/error.h"
#include "carf/core/log.h"

extern char** environ;

namespace carf::colmap {
namespace {

constexpr size_t kTailLines = 30;

std::string FindOnPath(const std::string& name) {
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : "";
  const char* path = std::getenv("PATH");
  std::string p = path ? path : "/usr/bin:/bin";
  size_t start = 0;
  while (start <= p.size()) {
    const size_t end = p.find(':', start);
    const std::string dir = p.substr(start, end == std::string::npos ? std::string::npos : end - start);
    const std::string candidate = (dir.empty() ? "." : dir) + "/" + name;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return "";
}

}  // namespace

ColmapCli::ColmapCli(std::string binary) {
  if (binary.empty()) {
    const char* env = std::getenv("CARF_COLMAP");
    binary = env && *env ? env : "colmap";
  }
  binary_ = binary;
}

std::string ColmapCli::Version() const {
  std::string first;
  const auto result = Run("help", {}, [&](const std::string& line) {
    if (first.empty() && line.find("COLMAP") != std::string::npos) first = line;
  });
  if (first.empty()) ThrowError("'{}' did not answer like COLMAP (exit {})", binary_, result.exit_code);
  return first;
}

ColmapRunResult ColmapCli::Run(const std::string& command, const std::vector<std::string>& args,
                               const std::function<void(const std::string&)>& on_line) const {
  const std::string exe = FindOnPath(binary_);
  if (exe.empty()) {
    ThrowError("COLMAP executable '{}' not found (install the 'colmap' package or set CARF_COLMAP)", binary_);
  }
  std::vector<std::string> argv_storage = {exe, command};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  {
    std::string cmdline;
    for (const auto& a : argv_storage) cmdline += (cmdline.empty() ? "" : " ") + a;
    log::Debug("running: {}", cmdline);
  }

  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) ThrowError("pipe failed: {}", std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) ThrowError("fork failed: {}", std::strerror(errno));
  if (pid == 0) {
    // Child: stdout and stderr into the pipe; headless Qt; no stdin.
    ::dup2(fds[1], STDOUT_FILENO);
    ::dup2(fds[1], STDERR_FILENO);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, STDIN_FILENO);
    ::setenv("QT_QPA_PLATFORM", "offscreen", 1);
    ::execv(exe.c_str(), argv.data());
    const char msg[] = "exec of colmap failed\n";
    [[maybe_unused]] ssize_t n = ::write(STDERR_FILENO, msg, sizeof(msg) - 1);
    ::_exit(127);
  }
  ::close(fds[1]);

  ColmapRunResult result;
  std::deque<std::string> tail;
  std::string pending;
  char buf[4096];
  auto emit = [&](std::string line) {
    while (!line.empty() && (line.back() == '\r')) line.pop_back();
    // COLMAP redraws some lines with \r; keep the last segment.
    const auto cr = line.rfind('\r');
    if (cr != std::string::npos) line = line.substr(cr + 1);
    if (line.empty()) return;
    log::Debug("colmap: {}", line);
    if (on_line) on_line(line);
    tail.push_back(line);
    if (tail.size() > kTailLines) tail.pop_front();
  };
  for (;;) {
    const ssize_t n = ::read(fds[0], buf, sizeof(buf));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    pending.append(buf, static_cast<size_t>(n));
    size_t pos;
    while ((pos = pending.find('\n')) != std::string::npos) {
      emit(pending.substr(0, pos));
      pending.erase(0, pos + 1);
    }
  }
  if (!pending.empty()) emit(pending);
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.tail.assign(tail.begin(), tail.end());
  return result;
}

void ColmapCli::RunChecked(const std::string& command, const std::vector<std::string>& args,
                           const std::function<void(const std::string&)>& on_line) const {
  const auto result = Run(command, args, on_line);
  if (result.exit_code != 0) {
    std::string last;
    for (auto it = result.tail.rbegin(); it != result.tail.rend(); ++it) {
      if (it->find_first_not_of(" =-") != std::string::npos) {
        last = *it;
        break;
      }
    }
    ThrowError("colmap {} failed (exit {}){}{}", command, result.exit_code, last.empty() ? "" : ": ", last);
  }
}

bool ParseColmapProgress(const std::string& line, int* done, int* total) {
  static const std::regex kFile(R"((?:Processed file|Matching image|Undistorting image) \[(\d+)/(\d+)\])");
  static const std::regex kBlock(R"(Matching block \[(\d+)/(\d+), (\d+)/(\d+)\])");
  std::smatch m;
  if (std::regex_search(line, m, kBlock)) {
    const int i = std::stoi(m[1]), ni = std::stoi(m[2]), j = std::stoi(m[3]), nj = std::stoi(m[4]);
    *done = (i - 1) * nj + j;
    *total = ni * nj;
    return true;
  }
  if (std::regex_search(line, m, kFile)) {
    *done = std::stoi(m[1]);
    *total = std::stoi(m[2]);
    return true;
  }
  return false;
}

}  // namespace carf::colmap
