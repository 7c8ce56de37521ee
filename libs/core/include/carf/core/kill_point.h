// Fault injection for the kill tests (docs/reliability.md): a named point in
// a stage where it can die. When the environment variable CARF_KILL_AT names
// the point ("commit.moved"), or its k-th pass ("commit.moved@2"), the
// process kills itself there with SIGKILL, as a scheduler or the OOM killer
// would: no destructor, no handler runs. Without the variable a point costs
// one comparison.
//
// Points: workspace.open (a writer holding the lock, before any work),
// write.rename (a file fully written, not yet renamed into place),
// commit.journal (outputs complete, the commit journal written, nothing
// moved), commit.aside (a previous output moved aside), commit.moved (a new
// output moved into place), commit.recorded (the manifest rewritten, the
// journal not yet removed), checkpoint.written (a training checkpoint
// saved).
#pragma once

namespace carf {

void KillPoint(const char* name);

}  // namespace carf
