// Real processes: the master, talkers and listeners as separate executables, started and
// killed by the test. Every wait is on a condition with a deadline; ports are ephemeral.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <random>
#include <regex>
#include <zmq.hpp>

#include "graph.pb.h"

#include "modelcap/core/strings.hpp"
#include "modelcap/graph/master.hpp"
#include "process.hpp"

namespace modelcap {
namespace {

using testing::binPath;
using testing::Process;

constexpr int kStartMs = 10000;

struct Master {
  std::unique_ptr<Process> proc;
  std::string address;
  static Master start(const std::string& address = "tcp://127.0.0.1:*") {
    Master m;
    m.proc = std::make_unique<Process>(
        std::vector<std::string>{binPath("modelcap"), "master", "--master", address});
    auto line = m.proc->waitForPrefix("modelcap master: listening on ", kStartMs);
    if (line) m.address = line->substr(line->rfind(' ') + 1);
    return m;
  }
};

std::unique_ptr<Process> node(const std::string& exe, const std::string& name,
                              const std::string& master, std::vector<std::string> params) {
  std::vector<std::string> argv{binPath(exe), "--name", name, "--master", master};
  for (auto& p : params) {
    argv.push_back("--param");
    argv.push_back(p);
  }
  return std::make_unique<Process>(argv);
}

struct Done {
  long received = -1;
  int inOrder = -1;
  long gaps = -1;
  long typeErrors = -1;
};

Done parseDone(const std::string& line) {
  Done d;
  std::smatch m;
  std::regex re("done received=(\\d+) inorder=(\\d) gaps=(\\d+) type_errors=(\\d+)");
  if (std::regex_search(line, m, re)) {
    d.received = std::stol(m[1]);
    d.inOrder = std::stoi(m[2]);
    d.gaps = std::stol(m[3]);
    d.typeErrors = std::stol(m[4]);
  }
  return d;
}

bool graphHasNode(const std::string& master, const std::string& name) {
  auto g = queryMaster(master, 1000);
  if (!g) return false;
  for (const auto& n : g->nodes())
    if (n.name() == name) return true;
  return false;
}

bool waitUntil(const std::function<bool()>& cond, int timeoutMs) {
  auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeoutMs);
  while (std::chrono::steady_clock::now() < deadline) {
    if (cond()) return true;
    // Polling the master is the condition; a short pause keeps it from spinning hot.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return cond();
}

// Sends `bytes` over a plain TCP connection to the master's port, as a careless neighbour's
// port scanner or a misdirected client would.
void sendRawTcp(const std::string& address, const std::string& bytes) {
  const auto colon = address.rfind(':');
  const int port = std::stoi(address.substr(colon + 1));
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &sa.sin_addr);
  ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa), 0);
  size_t sent = 0;
  while (sent < bytes.size()) {
    ssize_t n = send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;  // the master may hang up on garbage: that is fine
    sent += static_cast<size_t>(n);
  }
  close(fd);
}

TEST(MultiProcess, MasterSurvivesNoiseAndMalformedRequests) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  std::mt19937 rng(20261222);
  for (int attempt = 0; attempt < 10; ++attempt) {
    std::string noise(4096, '\0');
    for (auto& c : noise) c = static_cast<char>(rng() & 0xff);
    noise[0] = static_cast<char>(0x01 + (attempt & 0x7f));  // not 0xFF: ZMTP 1.0 framing
    sendRawTcp(master.address, noise);
  }
  // One request in two frames from a real ZeroMQ client: an error, not a stuck master.
  zmq::context_t ctx(1);
  zmq::socket_t dealer(ctx, zmq::socket_type::dealer);
  dealer.set(zmq::sockopt::linger, 0);
  dealer.connect(master.address);
  dealer.send(zmq::str_buffer("first"), zmq::send_flags::sndmore);
  dealer.send(zmq::str_buffer("second"), zmq::send_flags::none);
  zmq::pollitem_t items[] = {{dealer.handle(), 0, ZMQ_POLLIN, 0}};
  ASSERT_EQ(zmq_poll(items, 1, 5000), 1) << "the master did not answer a two-frame request";
  zmq::message_t replyBytes;
  ASSERT_TRUE(dealer.recv(replyBytes));
  msgs::MasterReply reply;
  ASSERT_TRUE(reply.ParseFromArray(replyBytes.data(), static_cast<int>(replyBytes.size())));
  EXPECT_FALSE(reply.ok());
  EXPECT_NE(reply.error().find("one frame per request"), std::string::npos) << reply.error();
  // A message beyond the size bound is dropped by the transport, and the master goes on.
  dealer.send(zmq::buffer(std::string(kMasterMaxRequestBytes + 1, 'x')), zmq::send_flags::none);
  // The master still serves the graph: queries answer, and a new node registers.
  ASSERT_TRUE(queryMaster(master.address, 2000).isOk());
  auto late = node("modelcap-test-listener", "late", master.address, {"expect=1000000"});
  ASSERT_TRUE(late->waitForPrefix("ready", kStartMs)) << late->output();
  EXPECT_TRUE(waitUntil([&] { return graphHasNode(master.address, "/late"); }, 5000));
  // And it still shuts down cleanly on SIGINT.
  master.proc->signal(SIGINT);
  EXPECT_EQ(master.proc->waitExit(5000), 0) << master.proc->output();
}

TEST(MultiProcess, IpcSocketFilesDoNotPileUp) {
  const std::string dir = str("/tmp/modelcap-test-ipc-", getpid());
  ASSERT_EQ(std::system(str("rm -rf ", dir, " && mkdir -p ", dir).c_str()), 0);
  // One file a killed process left (no such pid can exist), one of a live process (this one).
  const std::string stale = dir + "/999999999-1f2e.ipc";
  const std::string live = str(dir, "/", getpid(), "-3d4c.ipc");
  for (const auto& f : {stale, live}) std::fclose(std::fopen(f.c_str(), "w"));
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  Process talker({binPath("modelcap-test-talker"), "--master", master.address, "--param",
                  "count=10"},
                 {"MODELCAP_IPC_DIR=" + dir});
  EXPECT_EQ(talker.waitExit(10000), 0) << talker.rest();
  std::vector<std::string> left;
  if (DIR* d = opendir(dir.c_str())) {
    while (const dirent* e = readdir(d))
      if (e->d_name[0] != '.') left.push_back(e->d_name);
    closedir(d);
  }
  ASSERT_EQ(left.size(), 1u) << "the talker's own files and the stale one must be gone";
  EXPECT_EQ(dir + "/" + left[0], live);
  (void)std::system(str("rm -rf ", dir).c_str());
}

// A reliable publisher that exits at once after a burst of small messages, into a slow
// subscriber over IPC: everything arrives (the node waits until its subscribers have read
// to the end of stream), and when it cannot wait long enough, what was lost is counted.
TEST(MultiProcess, AReliablePublisherThatExitsDeliversItsTailOrItIsCounted) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  {
    auto listener = node("modelcap-test-listener", "slow", master.address,
                         {"expect=5000", "delay_us=300"});
    ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs));
    auto talker = node("modelcap-test-talker", "burst", master.address, {"count=5000"});
    EXPECT_EQ(talker->waitExit(30000), 0) << talker->rest();
    auto done = listener->waitForPrefix("done", 30000);
    ASSERT_TRUE(done) << listener->output();
    Done d = parseDone(*done);
    EXPECT_EQ(d.received, 5000) << "the stream's tail was lost when its publisher exited";
    EXPECT_EQ(d.gaps, 0);
  }
  {
    // The publisher may wait only 50 ms for its slow subscriber: the tail is lost, and the
    // subscriber says how much (from the end of stream or the master's final sequence
    // number), never 0 gaps.
    auto listener = node("modelcap-test-listener", "slower", master.address,
                         {"expect=5000", "delay_us=300"});
    ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs));
    auto talker = node("modelcap-test-talker", "hasty", master.address,
                       {"count=5000", "reliable_linger_ms=50"});
    EXPECT_EQ(talker->waitExit(30000), 0) << talker->rest();
    auto done = listener->waitForPrefix("done", 30000);
    ASSERT_TRUE(done) << listener->output();
    Done d = parseDone(*done);
    EXPECT_LT(d.received, 5000) << "nothing was lost: the test needs a slower subscriber";
    EXPECT_EQ(d.received + d.gaps, 5000) << *done;
    EXPECT_EQ(d.inOrder, 1);
  }
}

TEST(MultiProcess, SubscriberFirstThenPublisherBurstOf10000) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty()) << master.proc->output();
  auto listener = node("modelcap-test-listener", "listener", master.address, {"expect=10000"});
  ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs)) << listener->output();
  auto talker = node("modelcap-test-talker", "talker", master.address, {"count=10000"});
  auto done = listener->waitForPrefix("done", 60000);
  ASSERT_TRUE(done) << listener->output() << talker->rest();
  Done d = parseDone(*done);
  EXPECT_EQ(d.received, 10000);
  EXPECT_EQ(d.inOrder, 1);
  EXPECT_EQ(d.gaps, 0);
  EXPECT_EQ(talker->waitExit(10000), 0) << talker->rest();
  EXPECT_EQ(listener->waitExit(10000), 0);
}

TEST(MultiProcess, SlowSubscriberGetsBackPressureNotLoss) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  // 2000 messages of 16 KiB into a subscriber that spends 200 µs on each: the queues
  // (sendHwm + recvHwm) fill, and the publisher waits instead of dropping.
  auto listener = node("modelcap-test-listener", "slow", master.address,
                       {"expect=2000", "delay_us=200"});
  ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs));
  auto talker = node("modelcap-test-talker", "fast", master.address, {"count=2000", "size=16384"});
  auto done = listener->waitForPrefix("done", 90000);
  ASSERT_TRUE(done) << listener->output() << talker->rest();
  Done d = parseDone(*done);
  EXPECT_EQ(d.received, 2000);
  EXPECT_EQ(d.inOrder, 1);
  EXPECT_EQ(d.gaps, 0);
  EXPECT_EQ(talker->waitExit(10000), 0) << talker->rest();
}

TEST(MultiProcess, WrongTypeSubscriberLogsAndCountsWithoutCrashing) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  auto wrong = node("modelcap-test-listener", "wrong", master.address, {"as_log=true", "expect=1"});
  ASSERT_TRUE(wrong->waitForPrefix("ready", kStartMs));
  auto talker = node("modelcap-test-talker", "talker", master.address, {"count=50"});
  ASSERT_EQ(talker->waitExit(20000), 0) << talker->rest();
  auto err = wrong->waitFor(
      [](const std::string& l) { return l.find("but this subscriber expects modelcap.msgs.Log") != std::string::npos; },
      10000);
  EXPECT_TRUE(err) << wrong->output();
  // The counts reach the master with the next heartbeat.
  bool counted = waitUntil(
      [&] {
        auto g = queryMaster(master.address, 1000);
        if (!g) return false;
        for (const auto& t : g->topics())
          for (const auto& s : t.subscriber_stats())
            if (s.type_errors() == 50) return true;
        return false;
      },
      10000);
  EXPECT_TRUE(counted);
  wrong->signal(SIGINT);
  auto done = wrong->waitForPrefix("done", 5000);
  ASSERT_TRUE(done) << wrong->output();
  Done d = parseDone(*done);
  EXPECT_EQ(d.received, 0);
  EXPECT_EQ(d.typeErrors, 50);
  EXPECT_EQ(wrong->waitExit(5000), 0);
}

TEST(MultiProcess, KilledNodeLeavesWithinItsHeartbeatTimeout) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  auto victim = node("modelcap-test-listener", "victim", master.address, {"expect=1000000"});
  ASSERT_TRUE(victim->waitForPrefix("ready", kStartMs));
  ASSERT_TRUE(graphHasNode(master.address, "/victim"));
  victim->signal(SIGKILL);
  ASSERT_TRUE(victim->waitExit(5000));
  auto killedAt = std::chrono::steady_clock::now();
  // Default heartbeat timeout 1500 ms, liveness checked every 50 ms.
  EXPECT_TRUE(waitUntil([&] { return !graphHasNode(master.address, "/victim"); }, 1500 + 1000));
  auto gone = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - killedAt);
  std::printf("node left the graph %lld ms after SIGKILL\n", static_cast<long long>(gone.count()));
}

TEST(MultiProcess, SigintShutsANodeDownCleanly) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  auto n = node("modelcap-test-listener", "polite", master.address, {"expect=1000000"});
  ASSERT_TRUE(n->waitForPrefix("ready", kStartMs));
  n->signal(SIGINT);
  EXPECT_EQ(n->waitExit(3000), 0) << n->rest();
  // It unregistered itself: gone at once, not after a heartbeat timeout.
  auto g = queryMaster(master.address, 1000);
  ASSERT_TRUE(g.isOk());
  for (const auto& x : g->nodes()) EXPECT_NE(x.name(), "/polite");
}

TEST(MultiProcess, MasterRestartWhileDataFlowsLosesNothing) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  const std::string address = master.address;  // the restart binds the same port
  auto listener = node("modelcap-test-listener", "listener", address, {"expect=6000", "progress=true"});
  ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs));
  auto talker = node("modelcap-test-talker", "talker", address, {"count=6000", "rate=1000"});
  ASSERT_TRUE(listener->waitForPrefix("progress 1000", 20000)) << listener->output();
  master.proc->signal(SIGKILL);
  ASSERT_TRUE(master.proc->waitExit(5000));
  ASSERT_TRUE(listener->waitForPrefix("progress 2000", 20000)) << "data stops without the master";
  Master again = Master::start(address);
  ASSERT_EQ(again.address, address) << again.proc->output();
  EXPECT_TRUE(waitUntil([&] {
    return graphHasNode(address, "/listener") && graphHasNode(address, "/talker");
  }, 10000)) << "nodes did not re-register";
  auto done = listener->waitForPrefix("done", 30000);
  ASSERT_TRUE(done) << listener->output();
  Done d = parseDone(*done);
  EXPECT_EQ(d.received, 6000);
  EXPECT_EQ(d.inOrder, 1);
  EXPECT_EQ(d.gaps, 0);
  EXPECT_EQ(talker->waitExit(10000), 0);
}

TEST(MultiProcess, CliEchoAndPubExactlyOneHundredLines) {
  Master master = Master::start();
  ASSERT_FALSE(master.address.empty());
  Process echo({binPath("modelcap"), "--master", master.address, "topic", "echo", "/chatter",
                "--count", "100", "--json"});
  ASSERT_TRUE(waitUntil([&] {
    auto g = queryMaster(master.address, 1000);
    return g && g->topics_size() == 1 && g->topics(0).subscribers_size() == 1;
  }, kStartMs));
  Process pub({binPath("modelcap"), "--master", master.address, "topic", "pub", "/chatter",
               "modelcap.msgs.Header", "frame_id: \"x\"", "--count", "100", "--rate", "1000"});
  EXPECT_EQ(pub.waitExit(20000), 0) << pub.rest();
  EXPECT_EQ(echo.waitExit(20000), 0);
  std::string out = echo.rest();
  // stdout and stderr share the test's pipe: count the JSON lines.
  int lines = 0;
  for (const auto& l : split(out, '\n')) lines += !l.empty() && l[0] == '{';
  EXPECT_EQ(lines, 100) << out;
  EXPECT_NE(out.find("{\"stamp_ns\":\"0\",\"frame_id\":\"x\",\"seq\":\"0\"}"), std::string::npos);
}

TEST(MultiProcess, CliFailuresExitNonZeroWithAHint) {
  // No master at this address.
  std::string nowhere = "ipc:///tmp/modelcap-test-nowhere-" + std::to_string(getpid());
  Process list({binPath("modelcap"), "--master", nowhere, "node", "list"});
  EXPECT_EQ(list.waitExit(10000), 1);
  EXPECT_NE(list.rest().find("is `modelcap master` running?"), std::string::npos);

  Master master = Master::start();
  Process info({binPath("modelcap"), "--master", master.address, "topic", "info", "/nope"});
  EXPECT_EQ(info.waitExit(10000), 1);
  EXPECT_NE(info.rest().find("unknown topic '/nope'"), std::string::npos);

  Process badType({binPath("modelcap"), "--master", master.address, "topic", "pub", "/x",
                   "modelcap.msgs.Nope", "a: 1"});
  EXPECT_EQ(badType.waitExit(10000), 1);
  EXPECT_NE(badType.rest().find("unknown message type"), std::string::npos);

  Process badText({binPath("modelcap"), "--master", master.address, "topic", "pub", "/x",
                   "modelcap.msgs.Header", "frame_idd: 1"});
  EXPECT_EQ(badText.waitExit(10000), 1);
  EXPECT_NE(badText.rest().find("column"), std::string::npos);

  Process badUtf8({binPath("modelcap"), "--master", master.address, "topic", "pub", "/x",
                   "modelcap.msgs.Header", "frame_id: \"\\xff\\xfe\""});
  EXPECT_EQ(badUtf8.waitExit(10000), 1);
  EXPECT_NE(badUtf8.rest().find("not UTF-8"), std::string::npos) << badUtf8.rest();

  for (const char* rate : {"-5", "abc", "nan", "1e-300", "inf"}) {
    Process badRate({binPath("modelcap"), "--master", master.address, "topic", "pub", "/x",
                     "modelcap.msgs.Header", "frame_id: \"x\"", "--rate", rate});
    EXPECT_EQ(badRate.waitExit(10000), 1) << rate;
    const std::string said = badRate.rest();
    EXPECT_NE(said.find("between 0.001 and 1000000"), std::string::npos) << rate << ": " << said;
    EXPECT_LT(said.size(), 400u) << "a short message, not a 309-digit range: " << said;
  }

  // A node name the graph refuses: a usage error with the rule, not an uncaught exception.
  Process badName({binPath("modelcap-test-talker"), "--name", "bad name", "--master",
                   master.address});
  EXPECT_EQ(badName.waitExit(10000), 2);
  EXPECT_NE(badName.rest().find("use letters, digits"), std::string::npos) << badName.rest();

  Process badFlag({binPath("modelcap"), "topic", "echo"});
  EXPECT_NE(badFlag.waitExit(10000), 0);
}

TEST(MultiProcess, CliShowsTheGraph) {
  Master master = Master::start();
  auto listener = node("modelcap-test-listener", "listener", master.address, {"expect=1000000"});
  ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs));
  auto talker = node("modelcap-test-talker", "talker", master.address, {"count=1000000", "rate=100"});
  ASSERT_TRUE(waitUntil([&] { return graphHasNode(master.address, "/talker"); }, kStartMs));
  auto run = [&](std::vector<std::string> args) {
    std::vector<std::string> argv{binPath("modelcap"), "--master", master.address};
    argv.insert(argv.end(), args.begin(), args.end());
    Process p(argv);
    EXPECT_EQ(p.waitExit(10000), 0);
    return p.rest();
  };
  std::string nodes = run({"node", "list"});
  EXPECT_NE(nodes.find("/listener"), std::string::npos);
  EXPECT_NE(nodes.find("/talker"), std::string::npos);
  EXPECT_NE(run({"topic", "list", "-v"}).find("/chatter [modelcap.msgs.Header] 1 publisher(s), 1 subscriber(s)"),
            std::string::npos);
  std::string info = run({"topic", "info", "/chatter"});
  EXPECT_NE(info.find("gaps 0"), std::string::npos) << info;
  EXPECT_NE(run({"graph", "--dot"}).find("\"/talker\" -> \"/chatter\""), std::string::npos);
  EXPECT_NE(run({"node", "info", "/talker"}).find("/chatter [modelcap.msgs.Header]"), std::string::npos);
  std::string hz = run({"topic", "hz", "/chatter", "--reports", "2"});
  EXPECT_NE(hz.find("average rate"), std::string::npos) << hz;
}

}  // namespace
}  // namespace modelcap
