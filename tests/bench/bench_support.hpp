// Benchmark support: runs Google Benchmark, then prints a table comparing each measured
// candidate with a baseline measured in the same run (ratio and target).
#pragma once

#include <string>

namespace modelcap::bench {

struct Ratio {
  std::string label;      // row name in the table, e.g. "pub/sub ipc 1 MiB"
  std::string candidate;  // benchmark name (as Google Benchmark prints it)
  std::string baseline;   // benchmark name of the baseline
  std::string metric;     // "real_time" (per iteration, lower is better) or a counter name
  bool higherIsBetter = false;
  // Target on the ratio candidate/baseline (for real_time: the candidate's time over the
  // baseline's, so <= target is good; for rates: >= target is good). 0 = no target.
  double target = 0.0;
  // Extra allowance for latencies: pass when candidate <= target * baseline + slack.
  // For a counter, slack is in the counter's unit; for real_time, in slackUnit.
  double slack = 0.0;
  std::string slackUnit;  // "ns", "us" or "ms", for real_time
  // The baseline's counter when it differs from the candidate's: a benchmark that measures
  // both in one run (alternating them) reports them as two counters of one benchmark.
  std::string baselineMetric;
};

void addRatio(const Ratio& ratio);

// Runs the registered benchmarks and prints the ratio table. Returns the process exit code.
int runAndReport(int argc, char** argv, const std::string& title);

}  // namespace modelcap::bench
