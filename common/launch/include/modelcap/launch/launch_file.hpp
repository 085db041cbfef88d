// Launch files: YAML descriptions of a graph of node processes, loaded into a fully
// resolved LaunchPlan (every substitution, include, group namespace and executable path
// resolved) before anything starts. The format is documented in docs/launch.md.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "modelcap/core/status.hpp"

namespace modelcap {

// Where something was written: 1-based line and column, as in compiler messages.
struct SourceLocation {
  std::string file;
  int line = 0;
  int column = 0;
  std::string str() const;  // "file:line:column"
};

// Restart policy of a node that exits on its own (not during shutdown).
struct RespawnPolicy {
  bool enabled = false;
  double delaySec = 1.0;      // wait before the first restart, seconds
  double backoff = 2.0;       // each further restart waits backoff times longer (>= 1)
  double maxDelaySec = 30.0;  // cap on the wait, seconds
  int maxRestarts = -1;       // restarts allowed over the launch's life; -1 = unlimited
};

// One node process, fully resolved.
struct NodeSpec {
  std::string name;            // qualified name: "camera", or "/studio_a/camera" in a group
  std::string baseName;        // the name as written: "camera"
  std::string nameSpace;       // "" or "/studio_a" (groups nest: "/lab/studio_a")
  std::string executable;      // as written in the file: "modelcap-camera"
  std::string executablePath;  // absolute path; empty when not found (validation mode)
  std::vector<std::pair<std::string, std::string>> parameters;  // name -> value text
  std::vector<std::pair<std::string, std::string>> remaps;      // from -> to (namespaced)
  std::vector<std::string> extraArgs;                           // appended to argv as is
  std::vector<std::pair<std::string, std::string>> env;         // added to the parent's env
  RespawnPolicy respawn;
  bool required = false;          // when it ends (and is not respawned) the whole launch stops
  std::string machine;            // "" = no machine (runs only when no machine filter is given)
  SourceLocation location;        // the node's entry in its file
  std::vector<std::string> argv;  // full command line; argv[0] = executablePath or executable
};

// A PC of the lab. The address is documentation and becomes MODELCAP_HOST for its nodes.
struct MachineSpec {
  std::string name;
  std::string address;      // host name or IP; may be empty
  bool runsMaster = false;  // the master is started on this machine
  bool isDefault = false;   // nodes without `machine:` belong here
  SourceLocation location;
};

enum class MasterStart {
  kAuto,   // start one when none is reachable (on the master's machine)
  kNever,  // never start one; nodes wait for an existing master
};

struct MasterSpec {
  std::string address;  // tcp://HOST:PORT every node is given with --master
  std::string machine;  // where the master runs; "" = wherever the launch runs
  MasterStart start = MasterStart::kAuto;
  SourceLocation location;
};

// A declared launch argument with the value it resolved to.
struct LaunchArgSpec {
  std::string name;
  std::optional<std::string> defaultValue;  // none = the argument is required
  std::string description;
  std::string value;
};

struct LaunchPlan {
  std::string file;                   // the top-level launch file (absolute)
  std::vector<LaunchArgSpec> args;    // the top-level file's arguments
  std::vector<MachineSpec> machines;  // from every file, in order
  MasterSpec master;
  std::vector<NodeSpec> nodes;  // in start order

  const MachineSpec* findMachine(const std::string& name) const;
};

struct LoadOptions {
  // Directories searched for a bare executable name, before PATH.
  std::vector<std::string> binDirs;
  bool searchSelfDir = true;  // also the directory of the running binary (before binDirs)
  bool searchPath = true;     // then $PATH
  // true: a node of the selected machine whose executable is not found is an error.
  // false (validation / --print mode): it stays unresolved (executablePath empty) and
  // runLaunch refuses to start it.
  bool requireExecutables = true;
  // Only nodes that would start with this machine filter need executables ("" = all).
  std::string machine;
  // Environment lookup for $(env X); default ::getenv. Tests inject their own.
  std::function<std::optional<std::string>(const std::string&)> getEnv;
};

// Loads, validates and resolves a launch file. `args` holds the command line's
// name:=value pairs; each must be declared by the file. Every error names
// file:line:column and carries a hint.
Result<LaunchPlan> loadLaunchFile(const std::string& path,
                                  const std::map<std::string, std::string>& args = {},
                                  const LoadOptions& options = {});

// Splits command-line words "name:=value" into a map (duplicates and malformed words are
// errors).
Result<std::map<std::string, std::string>> parseLaunchArgs(const std::vector<std::string>& words);

// The nodes that start with `--machine machine` ("" = every node), in start order.
std::vector<const NodeSpec*> selectNodes(const LaunchPlan& plan, const std::string& machine);
// Whether a launch with this machine filter is the one that may start the master.
bool masterRunsHere(const LaunchPlan& plan, const std::string& machine);

// The resolved plan as text for `modelcap launch --print` (argv shell-quoted). With a
// machine filter, only that machine's nodes are listed.
std::string formatPlan(const LaunchPlan& plan, const std::string& machine = "");

// Finds an executable as loadLaunchFile does: a name with '/' relative to baseDir, else the
// self dir, binDirs, then PATH. Returns the absolute path or nullopt.
std::optional<std::string> findExecutable(const std::string& name, const std::string& baseDir,
                                          const LoadOptions& options);
// The folders searched before PATH: the running executable's own (when searchSelfDir), then
// binDirs.
std::vector<std::string> executableDirs(const LoadOptions& options);

// Quotes a word for a POSIX shell when it needs it ("a b" -> 'a b').
std::string shellQuote(const std::string& word);

// Levenshtein distance, for "did you mean" hints.
size_t editDistance(const std::string& a, const std::string& b);

}  // namespace modelcap
