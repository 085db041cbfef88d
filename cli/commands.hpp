// Verb groups of the `modelcap` command.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>

#include "modelcap/graph/node.hpp"

namespace modelcap::cli {

// Options every verb shares.
struct Globals {
  std::string master;  // --master; empty: $MODELCAP_MASTER or the default
  int timeoutMs = 2000;
};

// Each verb sets `run`; main calls it after parsing and exits with what it returns.
using Runner = std::function<int()>;

void addMasterCommand(CLI::App& app, Globals& g, Runner& run);
void addGraphCommands(CLI::App& app, Globals& g, Runner& run);  // node, topic, graph
void addLaunchCommand(CLI::App& app, Globals& g, Runner& run);
void addStudioCommand(CLI::App& app, Globals& g, Runner& run);   // studio render/sheet/bag
void addReplayCommands(CLI::App& app, Globals& g, Runner& run);  // bag replay/diff (after bag)
void addBagCommand(CLI::App& app, Globals& g,
                   Runner& run);  // bag record/info/cat/export/recover/play
void addEvalCommand(CLI::App& app, Globals& g, Runner& run);    // eval segmentation|avatar
void addAvatarCommand(CLI::App& app, Globals& g, Runner& run);  // avatar build|extract
void addExportCommand(CLI::App& app, Globals& g, Runner& run);  // export
void addTrackCommand(CLI::App& app, Globals& g, Runner& run);   // track
void addTrackEvalCommand(CLI::App& eval, Runner& run);          // eval tracking

// "/chatter" for "chatter": topic and node names typed on the command line are absolute.
std::string absoluteName(const std::string& name);

// Options for a node the CLI runs itself (echo, pub, record, play): an anonymous name
// under `group` (e.g. "/_modelcap_cli"), quiet, no /log, stopped by Ctrl-C.
NodeOptions toolNode(const Globals& g, const std::string& group, const std::string& role);

// References every msgs/ file so all message types are built in (all_messages.cpp).
int builtInMessageFiles();

// Prints "modelcap: <message>" on stderr and returns exit code 1.
int fail(const std::string& message);

}  // namespace modelcap::cli
