#include "carf/pipelines/process.h"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <csignal>
#include <cstring>

#include "carf/core/error.h"

namespace carf::pipelines {

namespace {

int ExitCodeOf(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status); }

// fork + exec without a shell; in the child, `out_fd` (when >= 0) becomes
// stdout and stderr.
pid_t Spawn(const std::filesystem::path& executable, const std::vector<std::string>& args, int out_fd, int close_fd) {
  std::vector<std::string> argv_storage = {executable.string()};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) ThrowError("fork: {}", std::strerror(errno));
  if (pid == 0) {
    // The child dies with its parent (a killed pipeline must not leave a
    // stage writing the workspace behind it).
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() == 1) ::_exit(137);
    if (out_fd >= 0) {
      ::dup2(out_fd, STDOUT_FILENO);
      ::dup2(out_fd, STDERR_FILENO);
      ::close(out_fd);
    }
    if (close_fd >= 0) ::close(close_fd);
    ::execv(argv[0], argv.data());
    const std::string msg = "cannot run " + argv_storage[0] + ": " + std::strerror(errno) + "\n";
    [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, msg.data(), msg.size());
    ::_exit(127);
  }
  return pid;
}

}  // namespace

int StartProcess(const std::filesystem::path& executable, const std::vector<std::string>& args,
                 const std::filesystem::path& log) {
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) ThrowError("cannot write {}: {}", log.string(), std::strerror(errno));
  const pid_t pid = Spawn(executable, args, fd, -1);
  ::close(fd);
  return pid;
}

std::filesystem::path ExecutableDir() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : self.parent_path();
}

std::pair<int, int> WaitAnyProcess() {
  int status = 0;
  pid_t pid = -1;
  while ((pid = ::waitpid(-1, &status, 0)) < 0) {
    if (errno != EINTR) ThrowError("waitpid: {}", std::strerror(errno));
  }
  return {pid, ExitCodeOf(status)};
}

ProcessResult RunProcess(const std::filesystem::path& executable, const std::vector<std::string>& args, bool capture) {
  int fds[2] = {-1, -1};
  if (capture && ::pipe(fds) != 0) ThrowError("pipe: {}", std::strerror(errno));
  const pid_t pid = Spawn(executable, args, capture ? fds[1] : -1, capture ? fds[0] : -1);
  ProcessResult r;
  if (capture) {
    ::close(fds[1]);
    std::array<char, 4096> buf{};
    ssize_t n = 0;
    while ((n = ::read(fds[0], buf.data(), buf.size())) > 0 || (n < 0 && errno == EINTR)) {
      if (n > 0) r.output.append(buf.data(), static_cast<size_t>(n));
    }
    ::close(fds[0]);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) ThrowError("waitpid: {}", std::strerror(errno));
  }
  r.exit_code = ExitCodeOf(status);
  return r;
}

}  // namespace carf::pipelines
