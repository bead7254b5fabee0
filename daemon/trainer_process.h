// The trainer as a child process (docs/learning.md, "The trainer contract"):
// fork, then in the child a low CPU priority (learning.nice, 19 by default)
// and the idle I/O class, the default signal mask and dispositions (the daemon blocks
// SIGTERM for its signalfd), stdout a pipe to the daemon, stderr the
// daemon's (the journal), every other descriptor closed, and SIGTERM when
// the thread that spawned it ends (PR_SET_PDEATHSIG: kill -9 of the daemon
// stops its trainer too, which checkpoints); then exec. Spawn from the
// thread that will own the child for its whole life.
//
// Ownership: a TrainerProcess owns the child. Destroying one whose child
// still runs kills it (SIGKILL) and reaps it, so no trainer outlives the
// learning thread. Thread-safety: one thread (the learning thread).
#pragma once

#include <sys/types.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/base/unique_fd.h"

namespace framescope::daemon {

class TrainerProcess {
 public:
  // argv[0] is the executable's absolute path; nice is the child's nice
  // value (1-19: learning.nice). Fails (naming it) when it is not
  // executable or fork fails; an exec that fails in the child exits 127,
  // as a shell does.
  static Result<std::unique_ptr<TrainerProcess>> Spawn(const std::vector<std::string>& argv,
                                                       int nice = 19);
  ~TrainerProcess();
  TrainerProcess(const TrainerProcess&) = delete;
  TrainerProcess& operator=(const TrainerProcess&) = delete;

  // Complete lines the child wrote since the last call, without waiting. A
  // line longer than 4 KiB is cut there (the contract's lines are short).
  void ReadLines(std::vector<std::string>& out);
  // Asks the trainer to checkpoint and stop (SIGTERM; it exits 75).
  void Terminate();
  // Once the child has ended: its exit code, or 128 + the signal that
  // killed it (a shell's convention). Never blocks.
  std::optional<int> Poll();
  pid_t pid() const { return pid_; }

 private:
  TrainerProcess(pid_t pid, UniqueFd out) : pid_(pid), out_(std::move(out)) {}
  pid_t pid_;
  UniqueFd out_;  // read end of the child's stdout, non-blocking
  std::string partial_;
  std::optional<int> exit_;
};

}  // namespace framescope::daemon
