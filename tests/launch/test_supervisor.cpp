// The supervisor with real child processes (launch_test_child). No sleeps: every wait is
// on a condition (a line of output, an event) with a deadline.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <thread>

#include "launch_test_util.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/launch/supervisor.hpp"

namespace modelcap {
namespace {

using testing::binDir;
using testing::CaptureStream;
using testing::nodeLines;
using testing::TempDir;
using Kind = LaunchEvent::Kind;
using Strings = std::vector<std::string>;

LoadOptions testOptions() {
  LoadOptions o;
  o.binDirs = {binDir()};
  o.searchSelfDir = false;
  o.searchPath = false;
  return o;
}

LaunchPlan load(const TempDir& dir, const std::string& yaml) {
  auto plan = loadLaunchFile(dir.write("main.yaml", yaml), {}, testOptions());
  if (!plan.isOk()) ADD_FAILURE() << plan.status().toString();
  return plan.isOk() ? *plan : LaunchPlan{};
}

// Records events from the supervisor thread for the test thread.
class EventLog {
 public:
  std::function<void(const LaunchEvent&)> callback() {
    return [this](const LaunchEvent& e) {
      std::lock_guard<std::mutex> lk(m_);
      events_.push_back(e);
    };
  }
  std::vector<LaunchEvent> events() const {
    std::lock_guard<std::mutex> lk(m_);
    return events_;
  }
  // "started a", "exited a 0", "stopping a", "killed a", "respawn a".
  Strings summary() const {
    Strings out;
    for (const auto& e : events()) {
      switch (e.kind) {
        case Kind::kStarted:
          out.push_back("started " + e.node);
          break;
        case Kind::kExited:
          out.push_back(str("exited ", e.node, " ", e.exitCode));
          break;
        case Kind::kStopping:
          out.push_back("stopping " + e.node);
          break;
        case Kind::kKilled:
          out.push_back("killed " + e.node);
          break;
        case Kind::kRespawnWait:
          out.push_back("respawn " + e.node);
          break;
      }
    }
    return out;
  }
  std::vector<pid_t> pids() const {
    std::vector<pid_t> out;
    for (const auto& e : events())
      if (e.kind == Kind::kStarted) out.push_back(e.pid);
    return out;
  }

 private:
  mutable std::mutex m_;
  std::vector<LaunchEvent> events_;
};

// Every process the supervisor started is reaped (not a zombie of ours) and gone.
void expectAllReaped(const EventLog& log) {
  for (pid_t pid : log.pids()) {
    int st;
    errno = 0;
    EXPECT_EQ(::waitpid(pid, &st, WNOHANG), -1) << "pid " << pid;
    EXPECT_EQ(errno, ECHILD) << "pid " << pid;
    EXPECT_EQ(::kill(pid, 0), -1) << "pid " << pid << " still exists";
  }
}

std::string exe() {
  return binDir() + "/launch_test_child";
}

TEST(Supervisor, PrefixesOutputLineExact) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: talker
    args: [--say, one, --err, two, --say, "  three  ", --long, "10000", --partial, tail]
)");
  CaptureStream out, err;
  EventLog log;
  RunOptions o;
  o.out = &out;
  o.err = &err;
  o.onEvent = log.callback();
  EXPECT_EQ(runLaunch(plan, o), 0);
  EXPECT_EQ(nodeLines(out.text()),
            (Strings{"[talker] one", "[talker]   three  ", "[talker] " + std::string(10000, 'x'),
                     "[talker] tail"}));
  EXPECT_EQ(nodeLines(err.text()), (Strings{"[talker] two"}));
  EXPECT_EQ(log.summary(), (Strings{"started talker", "exited talker 0"}));
  expectAllReaped(log);
}

TEST(Supervisor, PassesArgvAndEnvironment) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(machines:
  - name: lab1
    address: 10.1.2.3
group:
  namespace: studio_a
  machine: lab1
  nodes:
    - executable: launch_test_child
      name: cam
      parameters: {fps: 25, views: [front, back]}
      remaps: {/camera/image: /img}
      env: {GREETING: hello world}
      args: [--print-argv, --print-env, GREETING, --print-env, MODELCAP_HOST,
             --print-env, MODELCAP_MASTER]
)");
  CaptureStream out;
  RunOptions o;
  o.out = &out;
  o.logEvents = false;
  EXPECT_EQ(runLaunch(plan, o), 0);
  Strings expected;
  const auto& argv = plan.nodes.at(0).argv;
  for (size_t i = 1; i < argv.size(); ++i) expected.push_back("[/studio_a/cam] arg: " + argv[i]);
  expected.push_back("[/studio_a/cam] env GREETING=hello world");
  expected.push_back("[/studio_a/cam] env MODELCAP_HOST=10.1.2.3");
  expected.push_back("[/studio_a/cam] env MODELCAP_MASTER=" + plan.master.address);
  EXPECT_EQ(nodeLines(out.text()), expected);
  EXPECT_NE(std::find(argv.begin(), argv.end(), "/studio_a/camera/image:=/studio_a/img"),
            argv.end());
}

TEST(Supervisor, RespawnsWithBackoffUpToMaxRestarts) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: crasher
    args: [--say, start, --exit, "3"]
    respawn: {delay: 0.01, backoff: 2, max_restarts: 3}
)");
  CaptureStream out;
  EventLog log;
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  EXPECT_EQ(runLaunch(plan, o), 1);  // it never succeeded and nothing is left to run
  EXPECT_EQ(nodeLines(out.text()), (Strings(4, "[crasher] start")));
  EXPECT_NE(out.text().find("crasher stays down: it was restarted 3 times (max_restarts 3)"),
            std::string::npos)
      << out.text();
  EXPECT_EQ(log.summary(),
            (Strings{"started crasher", "exited crasher 3", "respawn crasher", "started crasher",
                     "exited crasher 3", "respawn crasher", "started crasher", "exited crasher 3",
                     "respawn crasher", "started crasher", "exited crasher 3"}));
  // The waits double: 10, 20, 40 ms (lower bounds only; the machine may be slower).
  auto events = log.events();
  std::vector<double> delays, gaps;
  for (size_t i = 0; i + 1 < events.size(); ++i) {
    if (events[i].kind != Kind::kRespawnWait) continue;
    delays.push_back(events[i].delaySec);
    gaps.push_back(std::chrono::duration<double>(events[i + 1].time - events[i].time).count());
  }
  EXPECT_EQ(delays, (std::vector<double>{0.01, 0.02, 0.04}));
  for (size_t i = 0; i < gaps.size(); ++i) EXPECT_GE(gaps[i], delays[i]) << i;
  expectAllReaped(log);
}

TEST(Supervisor, RespawnRecoversAfterCrashes) {
  TempDir dir;
  const std::string state = dir.path() + "/count";
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: flaky
    args: [--state, ")" + state + R"(", --crash-times, "2", --wait]
    respawn: {delay: 0.001, max_restarts: 5}
)");
  CaptureStream out;
  EventLog log;
  std::atomic<bool> stop{false};
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  o.stopRequested = &stop;
  int rc = -1;
  std::thread t([&] { rc = runLaunch(plan, o); });
  EXPECT_TRUE(out.waitForLine("[flaky] ready"));
  stop = true;
  t.join();
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(nodeLines(out.text()),
            (Strings{"[flaky] crash 1", "[flaky] crash 2", "[flaky] ready", "[flaky] got SIGINT"}));
  EXPECT_EQ(log.pids().size(), 3u);
  expectAllReaped(log);
}

TEST(Supervisor, RequiredNodeExitStopsEverythingWithItsCode) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: a
    args: [--wait]
  - executable: launch_test_child
    name: b
    args: [--wait]
  - executable: launch_test_child
    name: boss
    required: true
    args: [--say, working, --exit, "7"]
)");
  CaptureStream out;
  EventLog log;
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  o.shutdownTimeoutSec = 10;
  EXPECT_EQ(runLaunch(plan, o), 7);
  Strings s = log.summary();
  // b is stopped before a (reverse start order), and both after boss ended.
  auto at = [&](const std::string& what) {
    return std::find(s.begin(), s.end(), what) - s.begin();
  };
  EXPECT_LT(at("exited boss 7"), at("stopping b"));
  EXPECT_LT(at("stopping b"), at("stopping a"));
  EXPECT_EQ(std::count(s.begin(), s.end(), "killed a") + std::count(s.begin(), s.end(), "killed b"),
            0);
  EXPECT_EQ(log.pids().size(), 3u);
  expectAllReaped(log);
}

TEST(Supervisor, SigintStopsInReverseOrderAndKillsTheStubborn) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: first
    args: [--wait]
  - executable: launch_test_child
    name: stubborn
    args: [--ignore-sigint, --wait]
  - executable: launch_test_child
    name: last
    args: [--wait]
)");
  CaptureStream out;
  EventLog log;
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  struct sigaction before {};
  ::sigaction(SIGINT, nullptr, &before);
  o.handleSignals = true;
  o.shutdownTimeoutSec = 2.0;  // generous for the nodes that do stop; the stubborn one waits it out
  int rc = -1;
  std::thread t([&] { rc = runLaunch(plan, o); });
  for (const char* n : {"first", "stubborn", "last"})
    ASSERT_TRUE(out.waitForLine(str("[", n, "] ready"))) << out.text();
  ::kill(::getpid(), SIGINT);  // as a terminal's Ctrl-C would
  t.join();
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(log.summary(),
            (Strings{"started first", "started stubborn", "started last", "stopping last",
                     "exited last 0", "stopping stubborn", "killed stubborn", "exited stubborn 137",
                     "stopping first", "exited first 0"}));
  Strings lines = nodeLines(out.text());
  ASSERT_EQ(lines.size(), 6u) << out.text();
  Strings ready(lines.begin(), lines.begin() + 3);
  std::sort(ready.begin(), ready.end());
  EXPECT_EQ(ready, (Strings{"[first] ready", "[last] ready", "[stubborn] ready"}));
  EXPECT_EQ(Strings(lines.begin() + 3, lines.end()),
            (Strings{"[last] got SIGINT", "[stubborn] ignoring SIGINT", "[first] got SIGINT"}));
  // The supervisor's own handler is gone again: SIGINT is back to what it was.
  struct sigaction now {};
  ::sigaction(SIGINT, nullptr, &now);
  EXPECT_EQ(now.sa_handler, before.sa_handler);
  expectAllReaped(log);
}

TEST(Supervisor, StartsTheMasterFirstAndStopsItLast) {
  TempDir dir;
  const std::string up = dir.path() + "/master-up";
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: a
    args: [--wait]
)");
  CaptureStream out;
  EventLog log;
  std::atomic<bool> stop{false};
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  o.stopRequested = &stop;
  o.masterCommand = {exe(), "--say", "master here", "--touch", up, "--wait"};
  o.masterReachable = [&] { return std::filesystem::exists(up); };
  int rc = -1;
  std::thread t([&] { rc = runLaunch(plan, o); });
  ASSERT_TRUE(out.waitForLine("[a] ready")) << out.text();
  stop = true;
  t.join();
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(log.summary(), (Strings{"started master", "started a", "stopping a", "exited a 0",
                                    "stopping master", "exited master 0"}));
  expectAllReaped(log);
}

TEST(Supervisor, MachineFilterStartsOnlyThatMachine) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(machines:
  - name: lab1
    master: true
  - name: lab2
nodes:
  - executable: launch_test_child
    name: one
    machine: lab1
  - executable: launch_test_child
    name: two
    machine: lab2
  - executable: launch_test_child
    name: three
    machine: lab2
)");
  EventLog log;
  CaptureStream out;
  bool asked = false;
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  o.machine = "lab2";
  o.masterCommand = {exe(), "--wait"};
  o.masterReachable = [&] {
    asked = true;
    return false;
  };
  EXPECT_EQ(runLaunch(plan, o), 0);
  EXPECT_FALSE(asked);  // the master lives on lab1
  Strings s = log.summary();
  EXPECT_EQ(s.size(), 4u);
  EXPECT_EQ(std::count(s.begin(), s.end(), "exited two 0"), 1);
  EXPECT_EQ(std::count(s.begin(), s.end(), "exited three 0"), 1);
  Strings started;
  for (const auto& e : log.events())
    if (e.kind == Kind::kStarted) started.push_back(e.node);
  EXPECT_EQ(started, (Strings{"two", "three"}));
  expectAllReaped(log);

  o.machine = "lab3";
  CaptureStream err;
  o.err = &err;
  EXPECT_EQ(runLaunch(plan, o), 1);
  EXPECT_NE(err.text().find("unknown machine 'lab3'; the file declares: lab1, lab2"),
            std::string::npos)
      << err.text();
}

TEST(Supervisor, RefusesToStartWithoutExecutables) {
  TempDir dir;
  LoadOptions lo = testOptions();
  lo.requireExecutables = false;
  auto plan = loadLaunchFile(dir.write("main.yaml", R"(nodes:
  - executable: launch_test_child
    name: fine
  - executable: modelcap-missing
)"),
                             {}, lo);
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  CaptureStream out;
  EventLog log;
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  EXPECT_EQ(runLaunch(*plan, o), 1);
  EXPECT_TRUE(log.events().empty());
  EXPECT_NE(out.text().find("executable 'modelcap-missing' of node 'missing' not found"),
            std::string::npos)
      << out.text();
}

TEST(Supervisor, AllNodesEndingEndsTheLaunch) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: ok
  - executable: launch_test_child
    name: bad
    args: [--exit, "4"]
)");
  CaptureStream out;
  RunOptions o;
  o.out = &out;
  EXPECT_EQ(runLaunch(plan, o), 1);
  LaunchPlan good = load(dir, R"(nodes:
  - executable: launch_test_child
    name: ok
)");
  EXPECT_EQ(runLaunch(good, o), 0);
}

// Whether `pid` is gone (or only a zombie waiting for its new parent to reap it).
bool processGone(pid_t pid) {
  std::ifstream stat(str("/proc/", pid, "/stat"));
  if (!stat) return true;
  std::string all((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  size_t close = all.rfind(')');
  return close != std::string::npos && close + 2 < all.size() && all[close + 2] == 'Z';
}

TEST(Supervisor, LeavesNoOrphansBehind) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: parent
    args: [--grandchild, --exit, "0"]
)");
  CaptureStream out;
  RunOptions o;
  o.out = &out;
  EXPECT_EQ(runLaunch(plan, o), 0);
  pid_t grandchild = 0;
  for (const auto& l : nodeLines(out.text()))
    if (startsWith(l, "[parent] grandchild "))
      grandchild = static_cast<pid_t>(*parseInt(l.substr(20)));
  ASSERT_GT(grandchild, 0) << out.text();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!processGone(grandchild) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::yield();
  EXPECT_TRUE(processGone(grandchild)) << "grandchild " << grandchild << " survived";
}

TEST(Supervisor, MasterThatNeverComesUpFailsTheLaunch) {
  TempDir dir;
  LaunchPlan plan = load(dir, R"(nodes:
  - executable: launch_test_child
    name: a
)");
  CaptureStream out;
  EventLog log;
  RunOptions o;
  o.out = &out;
  o.onEvent = log.callback();
  o.masterCommand = {exe(), "--exit", "2"};
  o.masterReachable = [] { return false; };
  EXPECT_EQ(runLaunch(plan, o), 1);
  EXPECT_EQ(log.summary(), (Strings{"started master", "exited master 2"}));
  EXPECT_NE(out.text().find("the master did not come up at tcp://127.0.0.1:11411 (it exited)"),
            std::string::npos)
      << out.text();

  // A callback that starts the master elsewhere works too.
  bool up = false;
  o.masterCommand.clear();
  o.startMaster = [&] {
    up = true;
    return Status::ok();
  };
  o.masterReachable = [&] { return up; };
  EXPECT_EQ(runLaunch(plan, o), 0);
  EXPECT_TRUE(up);
}

}  // namespace
}  // namespace modelcap
