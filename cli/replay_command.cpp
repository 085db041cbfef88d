// `modelcap bag replay` and `modelcap bag diff`: deterministic replay tests.
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "commands.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/launch/launch_file.hpp"
#include "modelcap/replay/replay.hpp"

namespace modelcap::cli {
namespace {

struct ReplayArgs {
  std::string launch, bag, expect, out;
  std::vector<std::string> record, play, ignore, args;
  int repeat = 1;
  bool load = false;
  bool frameSets = false;
  int stepTimeoutS = 30;
};

// Busy threads, one per core, for "identical also under load".
class Load {
 public:
  explicit Load(bool on) {
    if (!on) return;
    unsigned n = std::max(1u, std::thread::hardware_concurrency());
    for (unsigned i = 0; i < n; ++i)
      threads_.emplace_back([this] {
        volatile double x = 1.0;
        while (!stop_.load(std::memory_order_relaxed)) x = std::sqrt(x + 1.0);
      });
  }
  ~Load() {
    stop_ = true;
    for (auto& t : threads_) t.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

int runReplayVerb(const ReplayArgs& a) {
  auto args = parseLaunchArgs(a.args);
  if (!args) return fail(args.status().message());
  const bool regenerate = std::getenv("MODELCAP_REGENERATE_GOLDEN") != nullptr;
  std::string out = a.out;
  if (out.empty())
    out = (std::filesystem::temp_directory_path() / "modelcap-replay-out.mcap").string();
  replay::ReplayOptions o;
  o.launchFile = a.launch;
  o.launchArgs = *args;
  o.bag = a.bag;
  o.playTopics = {a.play.begin(), a.play.end()};
  o.recordTopics = a.record;
  o.stepTimeoutMs = a.stepTimeoutS * 1000;
  o.groupFrameSets = a.frameSets;
  replay::DiffOptions d;
  d.ignoreFields = a.ignore;
  Load load(a.load);
  for (int run = 1; run <= a.repeat; ++run) {
    o.out = a.repeat > 1 ? str(out, ".", run) : out;
    auto r = replay::runReplay(o);
    if (!r) return fail(str("replay run ", run, ": ", r.status().message()));
    std::printf("run %d: played %llu, recorded %llu, acknowledgements %llu -> %s "
                "(graph up in %.2f s, played in %.2f s)\n",
                run, static_cast<unsigned long long>(r->played),
                static_cast<unsigned long long>(r->recorded),
                static_cast<unsigned long long>(r->acks), o.out.c_str(), r->startupS, r->playS);
    std::fflush(stdout);
    if (a.expect.empty()) continue;
    if (regenerate) {
      std::error_code ec;
      std::filesystem::copy_file(o.out, a.expect, std::filesystem::copy_options::overwrite_existing,
                                 ec);
      if (ec) return fail(str("cannot write the golden file ", a.expect, ": ", ec.message()));
      std::printf("regenerated golden %s (MODELCAP_REGENERATE_GOLDEN is set)\n", a.expect.c_str());
      return 0;
    }
    auto diff = replay::diffBags(a.expect, o.out, d);
    if (!diff) return fail(diff.status().message());
    if (*diff) {
      return fail(str("run ", run, " differs from ", a.expect, ": ", **diff,
                      "\n(if the change is intended, regenerate the golden file with "
                      "MODELCAP_REGENERATE_GOLDEN=1; see docs/replay.md)"));
    }
    std::printf("run %d: identical to %s\n", run, a.expect.c_str());
  }
  return 0;
}

int runDiffVerb(const std::string& a, const std::string& b, const std::vector<std::string>& ignore,
                bool noTimes) {
  replay::DiffOptions d;
  d.ignoreFields = ignore;
  d.compareTimes = !noTimes;
  auto diff = replay::diffBags(a, b, d);
  if (!diff) return fail(diff.status().message());
  if (*diff) {
    std::printf("first difference: %s\n", (*diff)->c_str());
    return 1;
  }
  std::printf("identical\n");
  return 0;
}

}  // namespace

void addReplayCommands(CLI::App& app, Globals& /*g*/, Runner& run) {
  CLI::App* bag = nullptr;
  try {
    bag = app.get_subcommand("bag");
  } catch (const CLI::OptionNotFound&) {
    bag = app.add_subcommand("bag", "MCAP bags");
  }
  auto a = std::make_shared<ReplayArgs>();
  auto* rp = bag->add_subcommand("replay",
                                 "Run a launch file under lock-step play of a bag, "
                                 "record outputs, compare with a golden bag");
  rp->add_option("LAUNCH", a->launch, "Launch file of the graph under test")
      ->required()
      ->check(CLI::ExistingFile);
  rp->add_option("BAG", a->bag, "Input bag")->required()->check(CLI::ExistingFile);
  rp->add_option("--record", a->record, "Output topics to record")->required();
  rp->add_option("--play", a->play, "Topics of the bag to play (default: all)");
  rp->add_option("--expect", a->expect, "Golden bag to compare with");
  rp->add_option("-o,--out", a->out, "Where to write the recording");
  rp->add_option("--ignore-field", a->ignore,
                 "Field left out of the comparison (wall-clock), "
                 "'path' or 'Type:path'");
  rp->add_option("--arg", a->args, "Launch argument name:=value");
  rp->add_option("--repeat", a->repeat, "Run N times; every run must match")
      ->check(CLI::PositiveNumber);
  rp->add_flag("--load", a->load, "Keep every core busy meanwhile");
  rp->add_flag("--frame-sets", a->frameSets,
               "Hand out consecutive messages of one type with equal log times (a frame set's "
               "images) as one step, so the graph works on them at once; the outputs stay "
               "fixed only if no node depends on the order within a set (the pipelines here "
               "wait for whole frame sets)");
  rp->add_option("--step-timeout", a->stepTimeoutS, "Seconds the graph may take for one message")
      ->capture_default_str();
  rp->callback([&run, a] { run = [a] { return runReplayVerb(*a); }; });

  struct Diff {
    std::string a, b;
    std::vector<std::string> ignore;
    bool noTimes = false;
  };
  auto d = std::make_shared<Diff>();
  auto* df = bag->add_subcommand("diff", "Compare two bags message by message");
  df->add_option("EXPECTED", d->a, "Golden bag")->required()->check(CLI::ExistingFile);
  df->add_option("ACTUAL", d->b, "Bag to check")->required()->check(CLI::ExistingFile);
  df->add_option("--ignore-field", d->ignore, "Field left out ('path' or 'Type:path')");
  df->add_flag("--no-times", d->noTimes, "Do not compare log and publish times");
  df->callback([&run, d] { run = [d] { return runDiffVerb(d->a, d->b, d->ignore, d->noTimes); }; });
}

}  // namespace modelcap::cli
