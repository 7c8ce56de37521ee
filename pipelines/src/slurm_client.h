// Slurm's command-line clients as functions (sbatch, squeue, scontrol,
// scancel), for the Slurm executor. Only the clients are used, so that any
// cluster a user can submit to from a shell works, whatever its version of
// the REST API or its accounting setup (finished jobs are read from squeue
// while the controller keeps them, MinJobAge, and from the workspace after).
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace carf::pipelines::slurm {

namespace fs = std::filesystem;

struct JobState {
  std::string state;   // PENDING, RUNNING, COMPLETED, FAILED, CANCELLED, TIMEOUT, ...
  std::string reason;  // why it waits or ended (Dependency, Resources, DependencyNeverSatisfied, None)
  std::string node;    // where it runs or ran
  double seconds = 0;  // time it ran so far
};

// A state from which a job does not come back (requeued jobs pass through PENDING).
bool IsFinished(const std::string& state);

class Client {
 public:
  // InputError (exit 2) naming what is missing when sbatch or its companions
  // are not on PATH.
  static Client FromPath();

  // sbatch --parsable ARGS: the job id; InputError with sbatch's own message
  // (an unknown partition, a bad option) naming `what` it was submitting.
  std::string Submit(const std::vector<std::string>& args, const std::string& what) const;
  // The jobs the controller still knows (all states); a job missing from the
  // answer has finished long enough ago to be forgotten.
  std::map<std::string, JobState> States(const std::vector<std::string>& ids) const;
  // The exit code of a job's batch script, -1 when unknown (forgotten).
  int ExitCode(const std::string& id) const;
  void Cancel(const std::vector<std::string>& ids) const;

 private:
  fs::path sbatch_, squeue_, scontrol_, scancel_;
};

// "a,b,c" for Join({"a", "b", "c"}, ",").
std::string Join(const std::vector<std::string>& items, const std::string& sep);

// A word for /bin/sh: single-quoted, with embedded quotes escaped.
std::string ShellQuote(const std::string& word);

// squeue's elapsed time ("M:SS", "H:MM:SS", "D-HH:MM:SS") in seconds; 0 when unreadable.
double ParseElapsed(const std::string& text);

}  // namespace carf::pipelines::slurm
