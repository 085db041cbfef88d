// `modelcap launch FILE [name:=value ...] [--machine NAME] [--print]`
#include <unistd.h>

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <optional>

#include "commands.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/launch/launch_file.hpp"
#include "modelcap/launch/supervisor.hpp"

namespace modelcap::cli {
namespace {

struct LaunchArgs {
  std::string file;
  std::vector<std::string> args;
  std::string machine;
  bool print = false;
  double shutdownTimeout = 5.0;
};

std::string selfPath() {
  char buf[PATH_MAX];
  ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return "modelcap";
  buf[n] = 0;
  return buf;
}

int runLaunchVerb(const Globals& g, const LaunchArgs& a) {
  auto args = parseLaunchArgs(a.args);
  if (!args) return fail(args.status().message());
  LoadOptions load;
  load.requireExecutables = !a.print;
  load.machine = a.machine;
  // --master stands in for $MODELCAP_MASTER (a master address in the file still wins).
  load.getEnv = [&g](const std::string& name) -> std::optional<std::string> {
    if (name == "MODELCAP_MASTER" && !g.master.empty()) return g.master;
    const char* v = std::getenv(name.c_str());
    if (!v) return std::nullopt;
    return std::string(v);
  };
  auto plan = loadLaunchFile(a.file, *args, load);
  if (!plan) {
    std::fprintf(stderr, "%s\n", plan.status().message().c_str());
    return 1;
  }
  if (a.print) {
    std::printf("%s", formatPlan(*plan, a.machine).c_str());
    return 0;
  }
  RunOptions run;
  run.machine = a.machine;
  run.handleSignals = true;
  run.shutdownTimeoutSec = a.shutdownTimeout;
  const std::string address = plan->master.address;
  run.masterReachable = [address] { return queryMaster(address, 300).isOk(); };
  run.masterCommand = {selfPath(), "master", "--master", address};
  return runLaunch(*plan, run);
}

}  // namespace

void addLaunchCommand(CLI::App& app, Globals& g, Runner& run) {
  auto a = std::make_shared<LaunchArgs>();
  auto* cmd = app.add_subcommand("launch", "Start the nodes of a launch file and supervise them");
  cmd->add_option("FILE", a->file, "Launch file (YAML), see docs/launch.md")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("ARGS", a->args, "Launch arguments name:=value");
  cmd->add_option("--machine", a->machine, "Start only the nodes of this machine");
  cmd->add_flag("--print", a->print, "Show the resolved plan and start nothing");
  cmd->add_option("--shutdown-timeout", a->shutdownTimeout,
                  "Seconds a node gets after SIGINT before SIGKILL")
      ->capture_default_str();
  cmd->callback([&g, &run, a] { run = [&g, a] { return runLaunchVerb(g, *a); }; });
}

}  // namespace modelcap::cli
