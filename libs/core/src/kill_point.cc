#include "carf/core/kill_point.h"

#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <string>

namespace carf {
namespace {

struct KillTarget {
  std::string name;  // empty: no point armed
  long hit = 1;      // which pass kills
};

// Read at every pass (a handful per stage), so a forked child can arm a point.
KillTarget Target() {
  return [] {
    KillTarget t;
    const char* v = std::getenv("CARF_KILL_AT");
    if (!v || !*v) return t;
    t.name = v;
    if (const auto at = t.name.find('@'); at != std::string::npos) {
      t.hit = std::max(1L, std::strtol(t.name.c_str() + at + 1, nullptr, 10));
      t.name.resize(at);
    }
    return t;
  }();
}

}  // namespace

void KillPoint(const char* name) {
  const KillTarget t = Target();
  if (t.name.empty() || t.name != name) return;
  static std::atomic<long> passes{0};
  if (passes.fetch_add(1) + 1 == t.hit) ::raise(SIGKILL);
}

}  // namespace carf
