#include "carf/pipelines/process.h"

#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <csignal>
#include <cstring>

#include "carf/core/error.h"

namespace carf::pipelines {

ProcessResult RunProcess(const std::filesystem::path& executable, const std::vector<std::string>& args, bool capture) {
  std::vector<std::string> argv_storage = {executable.string()};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  int fds[2] = {-1, -1};
  if (capture && ::pipe(fds) != 0) ThrowError("pipe: {}", std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) ThrowError("fork: {}", std::strerror(errno));
  if (pid == 0) {
    // The stage dies with the pipeline (a killed pipeline must not leave a
    // stage writing the workspace behind it).
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() == 1) ::_exit(137);
    if (capture) {
      ::dup2(fds[1], STDOUT_FILENO);
      ::dup2(fds[1], STDERR_FILENO);
      ::close(fds[0]);
      ::close(fds[1]);
    }
    ::execv(argv[0], argv.data());
    const std::string msg = "cannot run " + argv_storage[0] + ": " + std::strerror(errno) + "\n";
    [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, msg.data(), msg.size());
    ::_exit(127);
  }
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
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

}  // namespace carf::pipelines
