// Deterministic bag replay tests: a launch file under lock-step play, its output topics
// recorded, and the recording compared with a golden bag message by message.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "modelcap/core/status.hpp"

namespace modelcap::replay {

struct DiffOptions {
  // Fields left out of the comparison, documented as wall-clock: "field.path" in any type,
  // or "full.Type.Name:field.path" for one type. Log and publish times are compared unless
  // compareTimes is false.
  std::vector<std::string> ignoreFields;
  bool compareTimes = true;
};

// Compares two bags topic by topic: the message count per topic, then each topic's messages
// in log-time order (equal times in file order). The order across topics is not compared
// (the outputs of one lock-step step reach a recorder from several publishers in any order).
// Returns nullopt when they match, else the first difference in words: topic, index,
// field, both values.
Result<std::optional<std::string>> diffBags(const std::string& expected, const std::string& actual,
                                           const DiffOptions& options = {});

struct ReplayOptions {
  std::string launchFile;                   // the graph under test
  std::map<std::string, std::string> launchArgs;
  std::string bag;                          // input, played in lock-step with /clock
  std::set<std::string> playTopics;         // empty: every topic of the bag
  std::vector<std::string> recordTopics;    // output topics to record
  std::string out;                          // recording (MCAP, no compression)
  int startTimeoutMs = 30000;               // for the graph to come up
  int stepTimeoutMs = 30000;                // for the graph to finish one message
  bool quiet = true;                        // hide the nodes' output unless it fails
  bool groupFrameSets = false;              // a frame set's messages as one step (LockstepPacing)
  // Live instead of lock-step: the bag is played by its log times at `liveRate` times real
  // time (0: as fast as the graph's back-pressure allows), as cameras would send it; the run
  // ends when `liveExpect` messages are recorded (or stepTimeoutMs after the last one came).
  // The outputs equal the lock-step ones only while the graph keeps up: a speed test.
  bool live = false;
  double liveRate = 1.0;
  uint64_t liveExpect = 0;
};

struct ReplayResult {
  uint64_t played = 0;
  uint64_t recorded = 0;
  uint64_t acks = 0;
  double startupS = 0;  // from the start to the first message played (processes, wiring)
  double playS = 0;     // from the first message played to the last output recorded
  std::string nodeOutput;  // what the launched nodes printed
};

// Starts a private master (ephemeral port), the launch file's nodes on sim time, a recorder
// and a lock-step player in this process; plays the bag and writes the recording.
Result<ReplayResult> runReplay(const ReplayOptions& options);

}  // namespace modelcap::replay
