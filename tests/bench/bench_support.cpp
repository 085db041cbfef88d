#include "bench_support.hpp"

#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <vector>

namespace modelcap::bench {
namespace {

std::vector<Ratio>& ratios() {
  static std::vector<Ratio> r;
  return r;
}

struct Measured {
  double realTimeNs = 0;  // per iteration
  std::map<std::string, double> counters;
};

double toNs(double t, benchmark::TimeUnit unit) {
  switch (unit) {
    case benchmark::kNanosecond: return t;
    case benchmark::kMicrosecond: return t * 1e3;
    case benchmark::kMillisecond: return t * 1e6;
    case benchmark::kSecond: return t * 1e9;
  }
  return t;
}

class CollectingReporter : public benchmark::ConsoleReporter {
 public:
  std::map<std::string, Measured> results;
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const auto& run : runs) {
      if (run.error_occurred) continue;
      // Prefer the median aggregate when repetitions are used.
      std::string name = run.run_name.function_name;
      bool isAggregate = run.run_type == Run::RT_Aggregate;
      if (isAggregate && run.aggregate_name != "median") continue;
      if (!isAggregate && results.count(name) && results[name].realTimeNs > 0 && medianSeen_[name])
        continue;
      if (isAggregate) medianSeen_[name] = true;
      Measured m;
      m.realTimeNs = toNs(run.GetAdjustedRealTime(), run.time_unit);
      for (const auto& [k, c] : run.counters) m.counters[k] = c.value;
      results[name] = m;
    }
  }

 private:
  std::map<std::string, bool> medianSeen_;
};

std::string fmtValue(double v, const std::string& metric) {
  char buf[64];
  if (metric == "real_time") {
    if (v >= 1e6) std::snprintf(buf, sizeof buf, "%.2f ms", v / 1e6);
    else if (v >= 1e3) std::snprintf(buf, sizeof buf, "%.2f us", v / 1e3);
    else std::snprintf(buf, sizeof buf, "%.0f ns", v);
  } else if (metric == "bytes_per_second") {
    std::snprintf(buf, sizeof buf, "%.1f MB/s", v / 1e6);
  } else if (v >= 1e6) {
    std::snprintf(buf, sizeof buf, "%.2fM/s", v / 1e6);
  } else {
    std::snprintf(buf, sizeof buf, "%.4g", v);
  }
  return buf;
}

}  // namespace

void addRatio(const Ratio& ratio) { ratios().push_back(ratio); }

int runAndReport(int argc, char** argv, const std::string& title) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 2;
  CollectingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  if (ratios().empty()) return 0;

  std::printf("\n%s: candidate against a baseline measured in the same run\n", title.c_str());
  std::printf("%-36s %14s %14s %8s %10s %6s\n", "what", "candidate", "baseline", "ratio", "target",
              "ok");
  for (const auto& r : ratios()) {
    auto c = reporter.results.find(r.candidate);
    auto b = reporter.results.find(r.baseline);
    if (c == reporter.results.end() || b == reporter.results.end()) {
      std::printf("%-36s %14s %14s %8s %10s %6s\n", r.label.c_str(), "-", "-", "-", "-", "n/a");
      continue;
    }
    auto get = [&](const Measured& m, const std::string& metric) {
      if (metric == "real_time") return m.realTimeNs;
      auto it = m.counters.find(metric);
      return it == m.counters.end() ? 0.0 : it->second;
    };
    double cv = get(c->second, r.metric);
    double bv = get(b->second, r.baselineMetric.empty() ? r.metric : r.baselineMetric);
    double ratio = bv > 0 ? cv / bv : 0.0;
    std::string target = "-";
    const char* ok = "-";
    if (r.target > 0) {
      char buf[48];
      if (r.higherIsBetter) {
        std::snprintf(buf, sizeof buf, ">=%.2fx", r.target);
        ok = ratio >= r.target ? "yes" : "NO";
      } else if (r.slack > 0) {
        std::snprintf(buf, sizeof buf, "<=%.1fx+%g%s", r.target, r.slack, r.slackUnit.c_str());
        double slack = r.metric != "real_time" ? r.slack
                       : r.slack * (r.slackUnit == "us" ? 1e3 : r.slackUnit == "ms" ? 1e6 : 1.0);
        ok = cv <= r.target * bv + slack ? "yes" : "NO";
      } else {
        std::snprintf(buf, sizeof buf, "<=%.2fx", r.target);
        ok = ratio <= r.target ? "yes" : "NO";
      }
      target = buf;
    }
    std::printf("%-36s %14s %14s %7.2fx %10s %6s\n", r.label.c_str(),
                fmtValue(cv, r.metric).c_str(), fmtValue(bv, r.metric).c_str(), ratio,
                target.c_str(), ok);
  }
  return 0;
}

}  // namespace modelcap::bench
