// Middleware throughput and latency, each beside raw ZeroMQ doing the same in the same run:
// raw = an XPUB (NODROP, the same queue bounds) to a SUB, one frame per message, the
// payload copied into the frame once (as serialization does for modelcap), each side with
// its own ZeroMQ context (I/O thread) as two processes — or two modelcap nodes — have.
// Every receiver, raw or modelcap, reads the payload it got (one load per cache line), as
// a consumer does; modelcap's parse into the typed message is on top of that.
// Repetitions of raw and modelcap are interleaved at random so that a change of load on a
// shared machine falls on both sides alike.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <future>
#include <thread>
#include <vector>

#include <zmq.hpp>

#include "bench_support.hpp"
#include "blob.pb.h"
#include "modelcap/graph/master.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/node.hpp"

namespace modelcap {
namespace {

using Clock = std::chrono::steady_clock;

const std::string& masterAddr() {
  static MasterThread master;  // lives for the whole benchmark run
  return master.address();
}

NodeOptions nodeOpts(const std::string& name) {
  NodeOptions o;
  o.name = name;
  o.masterAddress = masterAddr();
  o.handleSignals = false;
  o.quiet = true;
  o.publishLog = false;
  return o;
}

// CPU time of the whole process (every thread, user + system): on a loaded machine the
// wall-clock rates swing widely, the CPU spent per message much less.
double cpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + t.tv_usec * 1e-6; };
  return s(u.ru_utime) + s(u.ru_stime);
}

// What a consumer does with a payload: reads all of it.
uint64_t touch(const void* data, size_t size) {
  const auto* p = static_cast<const volatile uint8_t*>(data);
  uint64_t sum = 0;
  for (size_t i = 0; i < size; i += 64) sum += p[i];
  return sum;
}

// A modelcap publisher queues at most sendHwm messages, and at most sendBufferBytes of
// large ones: raw ZeroMQ gets the same bound as its high-water mark.
int rawSendHwm(size_t size) {
  const NodeOptions defaults;
  if (size < 64 * 1024) return defaults.sendHwm;
  return static_cast<int>(std::clamp<size_t>(defaults.sendBufferBytes / size, 1, defaults.sendHwm));
}

int countFor(size_t size) { return size <= 1024 ? 200000 : size <= (1u << 20) ? 2000 : 300; }

void setTransport(bool tcp) {
  if (tcp) setenv("MODELCAP_TRANSPORT", "tcp", 1);
  else unsetenv("MODELCAP_TRANSPORT");
}

// ---- throughput --------------------------------------------------------------------------

void modelcapThroughput(benchmark::State& state, size_t size, bool tcp) {
  setTransport(tcp);
  const int n = countFor(size);
  static int serial = 0;
  const std::string topic = "/bench/tp" + std::to_string(serial++);
  msgs::Blob blob;
  blob.set_data(std::string(size, 'x'));
  for (auto _ : state) {
    Node subNode(nodeOpts("bench_sub"));
    std::atomic<int> got{0};
    auto sub = subNode.subscribe<msgs::Blob>(topic, [&](const msgs::Blob& b, const MessageInfo&) {
      benchmark::DoNotOptimize(touch(b.data().data(), b.data().size()));
      ++got;
    });
    Node pubNode(nodeOpts("bench_pub"));
    auto pub = pubNode.advertise<msgs::Blob>(topic);
    std::thread rx([&] { subNode.spinUntil([&] { return got.load() >= n; }, 120000); });
    // The first publish waits until the subscriber is connected: start timing after it.
    (void)pub->publish(blob);
    while (got.load() < 1) std::this_thread::yield();
    auto t0 = Clock::now();
    double cpu0 = cpuSeconds();
    for (int i = 1; i < n; ++i) (void)pub->publish(blob);
    rx.join();
    double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(secs);
    state.counters["cpu_us_per_msg"] = (cpuSeconds() - cpu0) / (n - 1) * 1e6;
    state.counters["bytes_per_second"] = static_cast<double>(size) * (n - 1) / secs;
    state.counters["msgs_per_second"] = (n - 1) / secs;
  }
}

void rawThroughput(benchmark::State& state, size_t size, bool tcp) {
  const int n = countFor(size);
  std::string payload(size, 'x');
  for (auto _ : state) {
    zmq::context_t ctx(1), subCtx(1);
    zmq::socket_t pub(ctx, zmq::socket_type::xpub);
    pub.set(zmq::sockopt::xpub_nodrop, 1);
    pub.set(zmq::sockopt::sndhwm, rawSendHwm(size));
    pub.set(zmq::sockopt::linger, 0);
    std::string ep = tcp ? "tcp://127.0.0.1:*" : "ipc:///tmp/modelcap-bench-raw-" + std::to_string(getpid());
    pub.bind(ep);
    ep = pub.get(zmq::sockopt::last_endpoint);
    zmq::socket_t sub(subCtx, zmq::socket_type::sub);
    sub.set(zmq::sockopt::rcvhwm, NodeOptions().recvHwm);
    sub.set(zmq::sockopt::linger, 0);
    sub.set(zmq::sockopt::subscribe, "");
    sub.connect(ep);
    zmq::message_t s;
    (void)pub.recv(s);  // the subscription has arrived: nothing sent from here on is lost
    std::atomic<int> got{0};
    std::thread rx([&] {
      zmq::message_t m;
      while (got.load() < n) {
        if (sub.recv(m)) {
          benchmark::DoNotOptimize(touch(m.data(), m.size()));
          ++got;
        }
      }
    });
    auto sendOne = [&] {
      zmq::message_t m(size);
      std::memcpy(m.data(), payload.data(), size);
      (void)pub.send(m, zmq::send_flags::none);
    };
    sendOne();
    while (got.load() < 1) std::this_thread::yield();
    auto t0 = Clock::now();
    double cpu0 = cpuSeconds();
    for (int i = 1; i < n; ++i) sendOne();
    rx.join();
    double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(secs);
    state.counters["cpu_us_per_msg"] = (cpuSeconds() - cpu0) / (n - 1) * 1e6;
    state.counters["bytes_per_second"] = static_cast<double>(size) * (n - 1) / secs;
    state.counters["msgs_per_second"] = (n - 1) / secs;
  }
}

// ---- latency (ping-pong round trip) --------------------------------------------------------

int rttCount(size_t size) { return size <= 1024 ? 5000 : 500; }

// Each round trip timed on its own. A preemption on a shared machine lengthens a few round
// trips by a time slice, which moves a mean a lot and the median not at all: rtt_us is the
// median round trip, rtt_p99_us shows the tail, and the iteration time is their sum.
class RoundTrips {
 public:
  explicit RoundTrips(int n) { us_.reserve(static_cast<size_t>(n)); }
  void add(Clock::time_point start) {
    us_.push_back(std::chrono::duration<double, std::micro>(Clock::now() - start).count());
  }
  void report(benchmark::State& state) {
    double total = 0;
    for (double u : us_) total += u;
    state.SetIterationTime(total * 1e-6);
    state.counters["rtt_us"] = quantile(0.5);
    state.counters["rtt_p99_us"] = quantile(0.99);
  }

 private:
  double quantile(double q) {
    if (us_.empty()) return 0;
    auto k = us_.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(us_.size() - 1));
    std::nth_element(us_.begin(), k, us_.end());
    return *k;
  }
  std::vector<double> us_;
};

void modelcapLatency(benchmark::State& state, size_t size, bool tcp) {
  setTransport(tcp);
  const int n = rttCount(size);
  static int serial = 0;
  const std::string ping = "/bench/ping" + std::to_string(serial), pong = "/bench/pong" + std::to_string(serial);
  ++serial;
  msgs::Blob blob;
  blob.set_data(std::string(size, 'x'));
  for (auto _ : state) {
    Node echoNode(nodeOpts("bench_echo"));
    auto back = echoNode.advertise<msgs::Blob>(pong);
    std::atomic<bool> stop{false};
    auto echoSub = echoNode.subscribe<msgs::Blob>(
        ping, [&](const msgs::Blob& b, const MessageInfo&) { (void)back->publish(b); });
    Node mainNode(nodeOpts("bench_ping"));
    int got = 0;
    auto sub = mainNode.subscribe<msgs::Blob>(pong, [&](const msgs::Blob& b, const MessageInfo&) {
      benchmark::DoNotOptimize(touch(b.data().data(), b.data().size()));
      ++got;
    });
    auto out = mainNode.advertise<msgs::Blob>(ping);
    std::thread echo([&] { echoNode.spinUntil([&] { return stop.load(); }, 120000); });
    // Warm up: both directions connected.
    (void)out->publish(blob);
    mainNode.spinUntil([&] { return got >= 1; }, 20000);
    RoundTrips rt(n);
    for (int i = 0; i < n; ++i) {
      auto t0 = Clock::now();
      int want = got + 1;
      (void)out->publish(blob);
      while (got < want) mainNode.spinOnce(100);
      rt.add(t0);
    }
    stop = true;
    echo.join();
    rt.report(state);
  }
}

void rawLatency(benchmark::State& state, size_t size, bool tcp) {
  const int n = rttCount(size);
  std::string payload(size, 'x');
  for (auto _ : state) {
    zmq::context_t ctxA(1), ctxB(1);  // the pinging side and the echoing side
    auto makePair = [&](const std::string& tag, zmq::socket_t& pub, zmq::socket_t& sub,
                        zmq::context_t& pubCtx, zmq::context_t& subCtx) {
      pub = zmq::socket_t(pubCtx, zmq::socket_type::xpub);
      pub.set(zmq::sockopt::xpub_nodrop, 1);
      pub.set(zmq::sockopt::linger, 0);
      std::string ep = tcp ? "tcp://127.0.0.1:*" : "ipc:///tmp/modelcap-bench-" + tag + std::to_string(getpid());
      pub.bind(ep);
      ep = pub.get(zmq::sockopt::last_endpoint);
      sub = zmq::socket_t(subCtx, zmq::socket_type::sub);
      sub.set(zmq::sockopt::linger, 0);
      sub.set(zmq::sockopt::subscribe, "");
      sub.connect(ep);
      zmq::message_t s;
      (void)pub.recv(s);
    };
    zmq::socket_t pingPub, pingSub, pongPub, pongSub;
    makePair("ping", pingPub, pingSub, ctxA, ctxB);
    makePair("pong", pongPub, pongSub, ctxB, ctxA);
    std::thread echo([&] {
      for (int i = 0; i < n; ++i) {
        zmq::message_t m;
        (void)pingSub.recv(m);
        zmq::message_t r(m.size());
        std::memcpy(r.data(), m.data(), m.size());
        (void)pongPub.send(r, zmq::send_flags::none);
      }
    });
    RoundTrips rt(n);
    for (int i = 0; i < n; ++i) {
      auto t0 = Clock::now();
      zmq::message_t m(size);
      std::memcpy(m.data(), payload.data(), size);
      (void)pingPub.send(m, zmq::send_flags::none);
      zmq::message_t r;
      (void)pongSub.recv(r);
      benchmark::DoNotOptimize(touch(r.data(), r.size()));
      rt.add(t0);
    }
    echo.join();
    rt.report(state);
  }
}

constexpr int kRepetitions = 5;
// Round trips swing most with where the scheduler puts the four busy threads (two
// callbacks, two ZeroMQ I/O threads) on a small shared machine: more, shorter samples.
constexpr int kLatencyRepetitions = 9;

struct Size {
  const char* name;
  size_t bytes;
};

void registerAll() {
  const Size tpSizes[] = {{"64B", 64}, {"1MiB", 1u << 20}, {"6.2MB", 1920u * 1080u * 3u}};
  for (bool tcp : {false, true}) {
    const char* tr = tcp ? "tcp" : "ipc";
    for (const auto& s : tpSizes) {
      std::string c = std::string("throughput/modelcap/") + tr + "/" + s.name;
      std::string b = std::string("throughput/raw/") + tr + "/" + s.name;
      benchmark::RegisterBenchmark(b.c_str(), rawThroughput, s.bytes, tcp)->UseManualTime()->Iterations(1)->Repetitions(kRepetitions)->ReportAggregatesOnly(true);
      benchmark::RegisterBenchmark(c.c_str(), modelcapThroughput, s.bytes, tcp)->UseManualTime()->Iterations(1)->Repetitions(kRepetitions)->ReportAggregatesOnly(true);
      bench::addRatio({str(tr, " throughput ", s.name), c, b, "bytes_per_second", true,
                       s.bytes >= (1u << 20) ? 0.9 : 0.0});
      bench::addRatio({str(tr, " cpu per message ", s.name, " (us)"), c, b, "cpu_us_per_msg", false});
    }
    const Size latSizes[] = {{"64B", 64}, {"1MiB", 1u << 20}};
    for (const auto& s : latSizes) {
      std::string c = std::string("latency/modelcap/") + tr + "/" + s.name;
      std::string b = std::string("latency/raw/") + tr + "/" + s.name;
      benchmark::RegisterBenchmark(b.c_str(), rawLatency, s.bytes, tcp)->UseManualTime()->Iterations(1)->Repetitions(kLatencyRepetitions)->ReportAggregatesOnly(true);
      benchmark::RegisterBenchmark(c.c_str(), modelcapLatency, s.bytes, tcp)->UseManualTime()->Iterations(1)->Repetitions(kLatencyRepetitions)->ReportAggregatesOnly(true);
      // Round trip = two one-way trips: the allowance is 1.2x + 10 us each way.
      bench::addRatio({str(tr, " round trip ", s.name, " median (us)"), c, b, "rtt_us", false, 1.2, 20.0});
      bench::addRatio({str(tr, " round trip ", s.name, " p99 (us)"), c, b, "rtt_p99_us", false});
    }
  }
}

}  // namespace
}  // namespace modelcap

int main(int argc, char** argv) {
  modelcap::registerAll();
  std::vector<char*> args(argv, argv + argc);
  std::string interleave = "--benchmark_enable_random_interleaving=true";
  bool given = false;
  for (char* a : args) given = given || std::string(a).rfind("--benchmark_enable_random_interleaving", 0) == 0;
  if (!given) args.insert(args.begin() + 1, interleave.data());
  int n = static_cast<int>(args.size());
  args.push_back(nullptr);
  return modelcap::bench::runAndReport(n, args.data(), "graph middleware vs raw ZeroMQ");
}
