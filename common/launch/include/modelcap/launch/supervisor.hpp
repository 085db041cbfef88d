// The launch supervisor: starts the nodes of a LaunchPlan as child processes, prefixes
// their output, respawns them, and shuts everything down in order.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "modelcap/core/status.hpp"
#include "modelcap/launch/launch_file.hpp"

namespace modelcap {

// What happened to a supervised process (for logs, tests and tools).
struct LaunchEvent {
  enum class Kind {
    kStarted,      // pid is the new process
    kExited,       // exitCode is set (128 + signal when killed by a signal)
    kStopping,     // SIGINT sent during shutdown
    kKilled,       // SIGKILL sent after the shutdown timeout
    kRespawnWait,  // waiting delaySec before the next start
  };
  Kind kind = Kind::kStarted;
  std::string node;  // qualified node name, or "master"
  pid_t pid = -1;
  int exitCode = 0;
  int signal = 0;  // the signal that ended the process, 0 if it exited
  double delaySec = 0;
  std::chrono::steady_clock::time_point time;
};

struct RunOptions {
  // Start only this machine's nodes (and the master if it lives here); "" = all.
  std::string machine;
  // Whether a master answers at plan.master.address. Unset: treated as unreachable.
  std::function<bool()> masterReachable;
  // How to get a master when none is reachable (only where masterRunsHere()): either a
  // command line spawned and supervised as the child "master" (started first, stopped
  // last, respawned if it dies), or a callback that starts one itself.
  std::vector<std::string> masterCommand;
  std::function<Status()> startMaster;
  double masterStartTimeoutSec = 10.0;  // wait for masterReachable() after starting it
  // Per node: how long to wait after SIGINT before SIGKILL, seconds.
  double shutdownTimeoutSec = 5.0;
  // Set from any thread to shut down (0 is returned). Checked at least every 50 ms.
  const std::atomic<bool>* stopRequested = nullptr;
  // Install SIGINT/SIGTERM handlers for the duration of runLaunch (the CLI sets this; a
  // second signal skips the wait and kills at once). One runLaunch at a time may do so.
  bool handleSignals = false;
  // Prefixed node output ("[name] line"); stderr lines go to `err` (nullptr = `out`).
  std::ostream* out = nullptr;  // nullptr = std::cout
  std::ostream* err = nullptr;
  bool logEvents = true;  // also write "[launch] ..." lines about starts and exits
  std::function<void(const LaunchEvent&)> onEvent;
};

// Runs the plan until a stop request (returns 0), until a required node ends (returns its
// exit code, 128 + signal if it was killed), or until every node has ended for good
// (returns 0 if all exited with 0, else 1). Returns 1 without starting anything when the
// plan cannot run here: an unknown machine, an unresolved executable, no master.
int runLaunch(const LaunchPlan& plan, const RunOptions& options);

}  // namespace modelcap
