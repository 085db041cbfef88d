// Middleware throughput and latency, each beside raw ZeroMQ doing the same in the same run:
// raw = an XPUB (NODROP, the same queue bounds) to a SUB, one frame per message, the
// payload copied into the frame once (as serialization does for modelcap), each side with
// its own ZeroMQ context (I/O thread) as two processes — or two modelcap nodes — have.
// Large frames are built by both in reused buffers (modelcap's FramePool, with the same
// bound on the bytes in flight): a fresh megabyte buffer per send costs about as much as
// the copy, and raw ZeroMQ given fresh ones would flatter the middleware.
// Every receiver, raw or modelcap, reads the payload it got (one load per cache line), as
// a consumer does; modelcap's parse into the typed message is on top of that. Large payloads
// are measured both ways a modelcap subscriber can take them: parsed into the message's
// std::string (a copy), and borrowed (BorrowBytes: read where the frame arrived), with the
// echo of the round trip publishing the borrowed bytes straight from the frame.
// A change of load on a shared machine must fall on both sides alike: throughput
// repetitions of raw and modelcap are interleaved at random, and the round trips of the two
// alternate in short blocks within one latency benchmark.
#include <benchmark/benchmark.h>
#include <malloc.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <random>
#include <thread>
#include <vector>

#include <zmq.hpp>

#include "../../common/graph/src/frame_pool.hpp"  // internal, header-only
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

BorrowBytes borrowing(bool borrow) {
  return borrow ? BorrowBytes{{msgs::Blob::kDataFieldNumber}} : BorrowBytes{};
}

// A frame of `size` bytes holding a copy of `data`, in a buffer of `pool` (large frames:
// waiting for room as a reliable modelcap publisher does), as modelcap builds its frames.
zmq::message_t pooledCopy(internal::FramePool& pool, const void* data, size_t size) {
  (void)pool.waitForRoom(size, 0, std::chrono::milliseconds(NodeOptions().sendTimeoutMs));
  zmq::message_t m = pool.make(size);
  std::memcpy(m.data(), data, size);
  return m;
}

std::shared_ptr<internal::FramePool> rawPool() {
  const NodeOptions d;
  return internal::FramePool::create(64, d.sendBufferBytes, d.sendBufferBytes);
}

// Counts payloads that did not arrive whole (a borrowed field missing would make a receiver
// touch nothing and an echo send nothing, and look fast).
std::atomic<uint64_t> g_shortPayloads{0};  // read by main()
void checkSize(size_t got, size_t want) {
  if (got != want) ++g_shortPayloads;
}

int countFor(size_t size) { return size <= 1024 ? 200000 : size <= (1u << 20) ? 2000 : 300; }

void setTransport(bool tcp) {
  if (tcp) setenv("MODELCAP_TRANSPORT", "tcp", 1);
  else unsetenv("MODELCAP_TRANSPORT");
}

// ---- throughput --------------------------------------------------------------------------

void modelcapThroughput(benchmark::State& state, size_t size, bool tcp, bool borrow) {
  setTransport(tcp);
  const int n = countFor(size);
  static int serial = 0;
  const std::string topic = "/bench/tp" + std::to_string(serial++);
  msgs::Blob blob;
  blob.set_data(std::string(size, 'x'));
  for (auto _ : state) {
    Node subNode(nodeOpts("bench_sub"));
    std::atomic<int> got{0};
    auto sub = subNode.subscribe<msgs::Blob>(
        topic,
        [&](const msgs::Blob& b, const MessageInfo& info) {
          const std::string_view data = borrow ? info.borrowedBytes(msgs::Blob::kDataFieldNumber) : b.data();
          checkSize(data.size(), size);
          benchmark::DoNotOptimize(touch(data.data(), data.size()));
          ++got;
        },
        QoS::reliable(), borrowing(borrow));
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
          checkSize(m.size(), size);
          benchmark::DoNotOptimize(touch(m.data(), m.size()));
          ++got;
        }
      }
    });
    auto pool = rawPool();
    auto sendOne = [&] {
      zmq::message_t m = pooledCopy(*pool, payload.data(), size);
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

// Round trips are timed one by one. A preemption on a shared machine lengthens a few of them
// by a time slice, which moves a mean a lot and the median not at all: rtt_us is the median,
// rtt_p99_us shows the tail.
class RoundTrips {
 public:
  explicit RoundTrips(int n) { us_.reserve(static_cast<size_t>(n)); }
  void add(double us) { us_.push_back(us); }
  double total() const {
    double t = 0;
    for (double u : us_) t += u;
    return t;
  }
  double quantile(double q) {
    if (us_.empty()) return 0;
    auto k = us_.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(us_.size() - 1));
    std::nth_element(us_.begin(), k, us_.end());
    return *k;
  }

 private:
  std::vector<double> us_;
};

template <typename F>
double timedUs(F&& f) {
  auto t0 = Clock::now();
  f();
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

// Two modelcap nodes, each with its own ZeroMQ context as two processes have: one publishes
// a Blob on ping, the other echoes what it receives on pong.
class ModelcapPingPong {
 public:
  // The transport is chosen by setTransport() before the nodes are made.
  ModelcapPingPong(size_t size, bool borrow)
      : echoNode_(nodeOpts("bench_echo")), mainNode_(nodeOpts("bench_ping")) {
    static int serial = 0;
    const std::string ping = "/bench/ping" + std::to_string(serial), pong = "/bench/pong" + std::to_string(serial);
    ++serial;
    blob_.set_data(std::string(size, 'x'));
    back_ = *echoNode_.advertise<msgs::Blob>(pong);
    echoSub_ = *echoNode_.subscribe<msgs::Blob>(
        ping,
        [this, borrow](const msgs::Blob& b, const MessageInfo& info) {
          if (borrow) (void)back_.publish(b, {{msgs::Blob::kDataFieldNumber, info.borrowedBytes(msgs::Blob::kDataFieldNumber)}});
          else (void)back_.publish(b);
        },
        QoS::reliable(), borrowing(borrow));
    sub_ = *mainNode_.subscribe<msgs::Blob>(
        pong,
        [this, borrow](const msgs::Blob& b, const MessageInfo& info) {
          const std::string_view data = borrow ? info.borrowedBytes(msgs::Blob::kDataFieldNumber) : b.data();
          checkSize(data.size(), blob_.data().size());
          benchmark::DoNotOptimize(touch(data.data(), data.size()));
          ++got_;
        },
        QoS::reliable(), borrowing(borrow));
    out_ = *mainNode_.advertise<msgs::Blob>(ping);
    echo_ = std::thread([this] { echoNode_.spinUntil([this] { return stop_.load(); }, 600000); });
    // Warm up: both directions connected (the first publish waits for the subscriber).
    roundTrip();
  }
  ~ModelcapPingPong() {
    stop_ = true;
    echo_.join();
  }
  void roundTrip() {
    int want = got_ + 1;
    (void)out_.publish(blob_);
    while (got_ < want) mainNode_.spinOnce(100);
  }

 private:
  Node echoNode_, mainNode_;
  msgs::Blob blob_;
  Publisher<msgs::Blob> back_, out_;
  Subscription echoSub_, sub_;
  std::atomic<bool> stop_{false};
  std::thread echo_;
  int got_ = 0;
};

// Raw ZeroMQ doing the same: XPUB (NODROP) to SUB both ways, the payload copied into the
// frame once on each send (as serialization does), each side with its own context.
class RawPingPong {
 public:
  RawPingPong(size_t size, bool tcp) : payload_(size, 'x'), ctxA_(1), ctxB_(1) {
    makePair("ping", pingPub_, pingSub_, ctxA_, ctxB_, tcp);
    makePair("pong", pongPub_, pongSub_, ctxB_, ctxA_, tcp);
    echo_ = std::thread([this] {
      for (;;) {
        zmq::message_t m;
        (void)pingSub_.recv(m);
        if (m.size() == 0) return;  // the stop message
        zmq::message_t r = pooledCopy(*echoPool_, m.data(), m.size());
        (void)pongPub_.send(r, zmq::send_flags::none);
      }
    });
    roundTrip();
  }
  ~RawPingPong() {
    (void)pingPub_.send(zmq::message_t(), zmq::send_flags::none);
    echo_.join();
  }
  void roundTrip() {
    zmq::message_t m = pooledCopy(*pingPool_, payload_.data(), payload_.size());
    (void)pingPub_.send(m, zmq::send_flags::none);
    zmq::message_t r;
    (void)pongSub_.recv(r);
    checkSize(r.size(), payload_.size());
    benchmark::DoNotOptimize(touch(r.data(), r.size()));
  }

 private:
  static void makePair(const std::string& tag, zmq::socket_t& pub, zmq::socket_t& sub,
                       zmq::context_t& pubCtx, zmq::context_t& subCtx, bool tcp) {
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
    (void)pub.recv(s);  // the subscription has arrived
  }
  std::string payload_;
  std::shared_ptr<internal::FramePool> pingPool_ = rawPool(), echoPool_ = rawPool();
  zmq::context_t ctxA_, ctxB_;
  zmq::socket_t pingPub_, pingSub_, pongPub_, pongSub_;
  std::thread echo_;
};

// The pairs (raw ZeroMQ, modelcap parsing, and for large payloads modelcap borrowing) are
// set up side by side and their round trips alternate in short blocks, in an order drawn at
// random: a change of load on a shared machine (which moves a round trip by half between runs
// seconds apart) falls on all of them alike. The idle pairs wait in a blocking receive.
// rtt_us / rtt_p99_us are modelcap's (parsed), borrowed_rtt_us / borrowed_rtt_p99_us
// modelcap's borrowing, raw_rtt_us / raw_rtt_p99_us raw ZeroMQ's; the iteration time is
// modelcap's parsed round trips summed.
void latency(benchmark::State& state, size_t size, bool tcp, bool withBorrowed) {
  constexpr int kBlock = 10;
  const int n = rttCount(size);
  std::mt19937 order(static_cast<uint32_t>(size) + (tcp ? 1u : 0u));
  setTransport(tcp);
  for (auto _ : state) {
    ModelcapPingPong mc(size, false);
    std::optional<ModelcapPingPong> mcBorrowed;
    if (withBorrowed) mcBorrowed.emplace(size, true);
    RawPingPong raw(size, tcp);
    RoundTrips mcUs(n), borrowedUs(n), rawUs(n);
    std::vector<int> sides = {0, 1};
    if (withBorrowed) sides.push_back(2);
    for (int done = 0; done < n; done += kBlock) {
      std::shuffle(sides.begin(), sides.end(), order);
      for (int side : sides) {
        for (int i = 0; i < kBlock; ++i) {
          if (side == 0) rawUs.add(timedUs([&] { raw.roundTrip(); }));
          else if (side == 1) mcUs.add(timedUs([&] { mc.roundTrip(); }));
          else borrowedUs.add(timedUs([&] { mcBorrowed->roundTrip(); }));
        }
      }
    }
    state.SetIterationTime(mcUs.total() * 1e-6);
    state.counters["rtt_us"] = mcUs.quantile(0.5);
    state.counters["rtt_p99_us"] = mcUs.quantile(0.99);
    if (withBorrowed) {
      state.counters["borrowed_rtt_us"] = borrowedUs.quantile(0.5);
      state.counters["borrowed_rtt_p99_us"] = borrowedUs.quantile(0.99);
    }
    state.counters["raw_rtt_us"] = rawUs.quantile(0.5);
    state.counters["raw_rtt_p99_us"] = rawUs.quantile(0.99);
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
      const bool large = s.bytes >= (1u << 20);
      std::string c = std::string("throughput/modelcap/") + tr + "/" + s.name;
      std::string cb = std::string("throughput/modelcap-borrowed/") + tr + "/" + s.name;
      std::string b = std::string("throughput/raw/") + tr + "/" + s.name;
      benchmark::RegisterBenchmark(b.c_str(), rawThroughput, s.bytes, tcp)->UseManualTime()->Iterations(1)->Repetitions(kRepetitions)->ReportAggregatesOnly(true);
      benchmark::RegisterBenchmark(c.c_str(), modelcapThroughput, s.bytes, tcp, false)->UseManualTime()->Iterations(1)->Repetitions(kRepetitions)->ReportAggregatesOnly(true);
      // Large payloads: the target is on the borrowing subscriber, the way modelcap takes a
      // large payload without a copy; the parsed figure is shown beside it (small ones
      // have no throughput target).
      bench::addRatio({str(tr, " throughput ", s.name, large ? " parsed" : ""), c, b, "bytes_per_second", true});
      bench::addRatio({str(tr, " cpu per message ", s.name, large ? " parsed" : "", " (us)"), c, b, "cpu_us_per_msg", false});
      if (!large) continue;
      benchmark::RegisterBenchmark(cb.c_str(), modelcapThroughput, s.bytes, tcp, true)->UseManualTime()->Iterations(1)->Repetitions(kRepetitions)->ReportAggregatesOnly(true);
      bench::addRatio({str(tr, " throughput ", s.name, " borrowed"), cb, b, "bytes_per_second", true, 0.9});
      bench::addRatio({str(tr, " cpu per message ", s.name, " borrowed (us)"), cb, b, "cpu_us_per_msg", false});
    }
    const Size latSizes[] = {{"64B", 64}, {"1MiB", 1u << 20}};
    for (const auto& s : latSizes) {
      const bool large = s.bytes >= (1u << 20);
      std::string name = std::string("latency/") + tr + "/" + s.name;
      benchmark::RegisterBenchmark(name.c_str(), latency, s.bytes, tcp, large)->UseManualTime()->Iterations(1)->Repetitions(kLatencyRepetitions)->ReportAggregatesOnly(true);
      // Round trip = two one-way trips: the allowance is 1.2x + 10 us each way. As for
      // throughput, a large payload's target is on the borrowing subscriber.
      const char* parsed = large ? " parsed" : "";
      bench::addRatio({str(tr, " round trip ", s.name, parsed, " median (us)"), name, name, "rtt_us", false,
                       large ? 0.0 : 1.2, large ? 0.0 : 20.0, "", "raw_rtt_us"});
      bench::addRatio({str(tr, " round trip ", s.name, parsed, " p99 (us)"), name, name, "rtt_p99_us", false, 0.0, 0.0, "", "raw_rtt_p99_us"});
      if (!large) continue;
      bench::addRatio({str(tr, " round trip ", s.name, " borrowed median (us)"), name, name, "borrowed_rtt_us", false, 1.2, 20.0, "", "raw_rtt_us"});
      bench::addRatio({str(tr, " round trip ", s.name, " borrowed p99 (us)"), name, name, "borrowed_rtt_p99_us", false, 0.0, 0.0, "", "raw_rtt_p99_us"});
    }
  }
}

}  // namespace
}  // namespace modelcap

int main(int argc, char** argv) {
  // Receive buffers of every size from a heap that keeps its pages: glibc otherwise maps
  // megabyte buffers fresh (or trims them back to the kernel), and the page faults and
  // zero-filling, which swing with the machine's state (6.2 MB raw throughput 1.8-5.5 GB/s
  // between runs), would drown what is measured. Raw ZeroMQ and modelcap share this process.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  modelcap::registerAll();
  std::vector<char*> args(argv, argv + argc);
  std::string interleave = "--benchmark_enable_random_interleaving=true";
  bool given = false;
  for (char* a : args) given = given || std::string(a).rfind("--benchmark_enable_random_interleaving", 0) == 0;
  if (!given) args.insert(args.begin() + 1, interleave.data());
  int n = static_cast<int>(args.size());
  args.push_back(nullptr);
  const int rc = modelcap::bench::runAndReport(n, args.data(), "graph middleware vs raw ZeroMQ");
  if (modelcap::g_shortPayloads.load() > 0) {
    std::fprintf(stderr, "bench_graph: %llu payloads arrived short: the figures above are wrong\n",
                 static_cast<unsigned long long>(modelcap::g_shortPayloads.load()));
    return 1;
  }
  return rc;
}
