#include "modelcap/graph/node_args.hpp"

#include <CLI/CLI.hpp>
#include <malloc.h>

#include <cstdio>
#include <cstdlib>

#include "modelcap/core/strings.hpp"
#include "modelcap/graph/names.hpp"

namespace modelcap {

void retainLargeAllocations() {
  // Blocks up to 256 MiB come from the heap, and up to 512 MiB of free heap top is kept.
  (void)mallopt(M_MMAP_THRESHOLD, 256 << 20);
  (void)mallopt(M_TRIM_THRESHOLD, 512 << 20);
}

NodeArgs::NodeArgs(std::string defaultName, std::string description, int argc,
                   const char* const* argv)
    : description_(std::move(description)) {
  retainLargeAllocations();
  program_ = argc > 0 ? argv[0] : "node";
  options_.name = defaultName;
  CLI::App app(description_, program_);
  app.set_help_flag();  // handled here so the parameter table can follow
  std::vector<std::string> params, remaps;
  std::string level = "info";
  bool simTime = false;
  app.add_flag("-h,--help", help_, "Print this help (with the node's parameters) and exit");
  app.add_option("--name", options_.name, "Node name")->capture_default_str();
  app.add_option("--namespace,--ns", options_.ns, "Namespace prefixed to node and topic names")
      ->capture_default_str();
  app.add_option("--master", options_.masterAddress,
                 "Master address (default: $MODELCAP_MASTER or tcp://127.0.0.1:11411)");
  app.add_option("--param,-p", params, "Set a parameter: name=value (repeatable)");
  app.add_option("--remap,-r", remaps, "Remap a topic: FROM:=TO (repeatable)");
  app.add_option("--log-level", level, "debug, info, warn or error")->capture_default_str();
  app.add_flag("--use-sim-time", simTime, "Take time from /clock (same as use_sim_time:=true)");
  helpText_ = app.help();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    error_ = e.what();
    return;
  }
  for (const auto& p : params) {
    Status s = params_.addOverride(p);
    if (!s.isOk()) error_ = s.message();
  }
  for (const auto& r : remaps) {
    Status s = options_.remaps.add(options_.ns, r);
    if (!s.isOk()) error_ = s.message();
  }
  // A name the graph would refuse is a usage error here, not an exception in the node later.
  if (error_.empty()) {
    if (auto name = resolveName(options_.ns, options_.name); !name) {
      error_ = str("--name '", options_.name, "': ", name.status().message());
    }
  }
  if (level == "debug") options_.logLevel = LogLevel::kDebug;
  else if (level == "info") options_.logLevel = LogLevel::kInfo;
  else if (level == "warn") options_.logLevel = LogLevel::kWarn;
  else if (level == "error") options_.logLevel = LogLevel::kError;
  else error_ = str("--log-level '", level, "' is not one of debug, info, warn, error");
  // MODELCAP_USE_SIM_TIME=1 puts every node of a process tree on sim time (replay tests).
  const char* envSim = std::getenv("MODELCAP_USE_SIM_TIME");
  options_.useSimTime = simTime || (envSim && parseBool(envSim).value_or(false));
}

std::optional<int> NodeArgs::finish() {
  // use_sim_time is a parameter of every node.
  bool sim = params_.declare("use_sim_time", options_.useSimTime,
                             "take time from the /clock topic (bag replay)");
  options_.useSimTime = sim;
  if (help_) {
    std::printf("%s\n%s", helpText_.c_str(), params_.helpText().c_str());
    return 0;
  }
  if (!error_.empty()) {
    std::fprintf(stderr, "%s: %s\nRun '%s --help' for the options and parameters.\n",
                 program_.c_str(), error_.c_str(), program_.c_str());
    return 2;
  }
  Status s = params_.check();
  if (!s.isOk()) {
    std::fprintf(stderr, "%s: %s\n", program_.c_str(), s.message().c_str());
    return 2;
  }
  return std::nullopt;
}

}  // namespace modelcap
