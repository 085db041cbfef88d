// The command line every node accepts: --name, --namespace, --master, --param name=value,
// --remap FROM:=TO, --log-level, --help (which also lists the node's parameters).
//
//   int main(int argc, char** argv) {
//     modelcap::NodeArgs args("talker", "Publishes a greeting.", argc, argv);
//     double rate = args.params().declare("rate_hz", 10.0, "messages per second");
//     if (auto exit = args.finish()) return *exit;   // --help, or a bad flag/parameter
//     modelcap::Node node(args.nodeOptions());
//     ...
//     return node.spin();
//   }
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "modelcap/graph/node.hpp"
#include "modelcap/graph/params.hpp"

namespace modelcap {

// Keeps freed large blocks in the process instead of handing them back to the kernel.
// Image pipelines allocate and free megabyte buffers for every frame (decoded images,
// masks, messages); glibc's default returns each to the kernel (mmap above its threshold,
// heap trimming), and the page faults of taking them back cost more than the work on the
// frame: 0.7 s of a 3.3 s lock-step replay of the arm-raise sample. Resident memory stays at
// the working set's peak. Called by NodeArgs (every node) and by the modelcap CLI.
void retainLargeAllocations();

class NodeArgs {
 public:
  NodeArgs(std::string defaultName, std::string description, int argc, const char* const* argv);

  ParamSet& params() { return params_; }
  // After all parameters are declared: prints help or an error and returns the exit code
  // the program should end with; nullopt when the node should run.
  std::optional<int> finish();
  const NodeOptions& nodeOptions() const { return options_; }

 private:
  std::string description_;
  std::string program_;
  NodeOptions options_;
  ParamSet params_;
  bool help_ = false;
  std::string helpText_;
  std::string error_;
};

}  // namespace modelcap
