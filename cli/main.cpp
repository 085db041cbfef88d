// modelcap: the command line of the capture graph.
#include <cstdio>

#include <unistd.h>

#include "commands.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/graph/node_args.hpp"

namespace modelcap::cli {
std::string absoluteName(const std::string& name) {
  return name.empty() || name[0] == '/' ? name : "/" + name;
}

NodeOptions toolNode(const Globals& g, const std::string& group, const std::string& role) {
  NodeOptions o;
  o.name = str(group, "/", role, "_", getpid());
  o.masterAddress = masterAddress(g.master);
  o.publishLog = false;
  o.quiet = true;
  o.handleSignals = true;
  return o;
}

int fail(const std::string& message) {
  std::fprintf(stderr, "modelcap: %s\n", message.c_str());
  return 1;
}
}  // namespace modelcap::cli

int main(int argc, char** argv) {
  using namespace modelcap::cli;
  modelcap::retainLargeAllocations();  // the player, recorder and replay move frames too
  CLI::App app("modelcap: capture a person's shape, appearance and motion with ordinary cameras.",
               "modelcap");
  app.require_subcommand(1);
  app.fallthrough();
  Globals g;
  (void)builtInMessageFiles();  // every modelcap.msgs type known to topic pub/echo
  Runner run;
  app.add_option("--master", g.master,
                 "Master address (default: $MODELCAP_MASTER or tcp://127.0.0.1:11411)");
  addMasterCommand(app, g, run);
  addGraphCommands(app, g, run);
  addLaunchCommand(app, g, run);
  addStudioCommand(app, g, run);
  addEvalCommand(app, g, run);
  addAvatarCommand(app, g, run);
  addExportCommand(app, g, run);
  addTrackCommand(app, g, run);
  addBagCommand(app, g, run);
  addReplayCommands(app, g, run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; every usage error exits 1 (not CLI11's own codes), with
    // its message and the hint to --help.
    const int code = app.exit(e);
    return code == 0 ? 0 : 1;
  }
  if (!run) return fail("nothing to do; see 'modelcap --help'");
  return run();
}
