#include "slurm_client.h"

#include <unistd.h>

#include <cstdlib>
#include <sstream>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/pipelines/process.h"

namespace carf::pipelines::slurm {

namespace {

fs::path FindOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) continue;
    const fs::path candidate = fs::path(dir) / name;
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec) && ::access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return {};
}

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\r')) s.pop_back();
  size_t b = 0;
  while (b < s.size() && (s[b] == ' ' || s[b] == '\n')) ++b;
  return s.substr(b);
}


}  // namespace

bool IsFinished(const std::string& state) {
  return state != "PENDING" && state != "RUNNING" && state != "CONFIGURING" && state != "COMPLETING" &&
         state != "SUSPENDED" && state != "REQUEUED" && state != "REQUEUE_HOLD" && state != "REQUEUE_FED" &&
         state != "RESIZING" && state != "SIGNALING" && state != "STAGE_OUT" && state != "STOPPED";
}

Client Client::FromPath() {
  Client c;
  c.sbatch_ = FindOnPath("sbatch");
  c.squeue_ = FindOnPath("squeue");
  c.scontrol_ = FindOnPath("scontrol");
  c.scancel_ = FindOnPath("scancel");
  if (c.sbatch_.empty()) {
    ThrowInput("--executor slurm: sbatch not found on PATH; install Slurm's client tools (Debian: slurm-client) or use "
               "--executor local");
  }
  for (const auto& [tool, path] : {std::pair{"squeue", c.squeue_}, {"scontrol", c.scontrol_}, {"scancel", c.scancel_}}) {
    if (path.empty()) ThrowInput("--executor slurm: {} not found on PATH beside {}", tool, c.sbatch_.string());
  }
  return c;
}

std::string Client::Submit(const std::vector<std::string>& args, const std::string& what) const {
  std::vector<std::string> a = {"--parsable"};
  a.insert(a.end(), args.begin(), args.end());
  const ProcessResult r = RunProcess(sbatch_, a, true);
  const std::string out = Trim(r.output);
  // --parsable prints "ID" or "ID;CLUSTER"; anything else is sbatch's error.
  const std::string id = out.substr(0, out.find(';'));
  const bool numeric = !id.empty() && id.find_first_not_of("0123456789") == std::string::npos;
  if (r.exit_code != 0 || !numeric) {
    std::string message = out.substr(out.find_last_of('\n') == std::string::npos ? 0 : out.find_last_of('\n') + 1);
    if (message.rfind("sbatch: error: ", 0) == 0) message = message.substr(15);
    ThrowInput("sbatch refused the {} job: {}", what, message.empty() ? fmt::format("exit {}", r.exit_code) : message);
  }
  return id;
}

std::map<std::string, JobState> Client::States(const std::vector<std::string>& ids) const {
  std::map<std::string, JobState> states;
  if (ids.empty()) return states;
  const ProcessResult r = RunProcess(squeue_, {"-h", "--states=all", "-o", "%i|%T|%r|%M|%N", "-j", Join(ids, ",")}, true);
  // A list of only forgotten ids is an error ("Invalid job id specified"):
  // all of them finished, which the empty answer says.
  if (r.exit_code != 0) {
    if (r.output.find("Invalid job id") != std::string::npos) return states;
    ThrowError("squeue failed (exit {}): {}", r.exit_code, Trim(r.output));
  }
  std::istringstream lines(r.output);
  for (std::string line; std::getline(lines, line);) {
    std::vector<std::string> f;
    std::istringstream fields(line);
    for (std::string x; std::getline(fields, x, '|');) f.push_back(Trim(x));
    if (f.size() < 4) continue;
    f.resize(5);  // getline drops an empty last field (no node yet)
    states[f[0]] = {f[1], f[2], f[4], ParseElapsed(f[3])};
  }
  return states;
}

int Client::ExitCode(const std::string& id) const {
  const ProcessResult r = RunProcess(scontrol_, {"show", "job", "-o", id}, true);
  if (r.exit_code != 0) return -1;
  const size_t at = r.output.find(" ExitCode=");
  if (at == std::string::npos) return -1;
  return std::atoi(r.output.c_str() + at + 10);  // "ExitCode=2:0": the script's code, then the signal
}

void Client::Cancel(const std::vector<std::string>& ids) const {
  if (!ids.empty()) RunProcess(scancel_, ids, true);
}

std::string Join(const std::vector<std::string>& items, const std::string& sep) {
  std::string out;
  for (const std::string& x : items) out += (out.empty() ? "" : sep) + x;
  return out;
}

std::string ShellQuote(const std::string& word) {
  std::string out = "'";
  for (char c : word) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
}

double ParseElapsed(const std::string& text) {
  double days = 0;
  std::string rest = text;
  if (const size_t dash = rest.find('-'); dash != std::string::npos) {
    days = std::atof(rest.substr(0, dash).c_str());
    rest = rest.substr(dash + 1);
  }
  double total = 0;
  std::istringstream parts(rest);
  for (std::string p; std::getline(parts, p, ':');) {
    if (p.empty() || p.find_first_not_of("0123456789") != std::string::npos) return 0;
    total = total * 60 + std::atof(p.c_str());
  }
  return days * 86400 + total;
}

}  // namespace carf::pipelines::slurm
