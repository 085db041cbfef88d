// Two "machines" on a lab network: two network namespaces joined by a veth pair, each
// process with its own host name (UTS namespace), so the subscriber cannot use IPC and
// must reach the publisher at the address the publisher advertised. The only
// configuration is MODELCAP_MASTER; MODELCAP_HOST, MODELCAP_BIND and MODELCAP_TRANSPORT
// are unset, so each node advertises the local address of its route to the master.
//
// Needs root (CAP_NET_ADMIN and CAP_SYS_ADMIN) and the `ip` binary; skips otherwise.
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <fstream>
#include <regex>
#include <sstream>

#include "modelcap/core/strings.hpp"
#include "process.hpp"

namespace modelcap {
namespace {

using testing::binPath;
using testing::Process;

constexpr int kStartMs = 15000;

std::string findIp() {
  for (const char* p : {"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"}) {
    if (access(p, X_OK) == 0) return p;
  }
  return "";
}

// Effective capability bit `cap` of this process (CapEff in /proc/self/status).
bool hasCapability(int cap) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("CapEff:", 0) == 0) {
      unsigned long long bits = std::stoull(line.substr(7), nullptr, 16);
      return (bits >> cap) & 1ull;
    }
  }
  return false;
}

// Runs a command to completion; returns its exit code (output in `out`).
int run(const std::vector<std::string>& argv, std::string* out = nullptr) {
  Process p(argv);
  auto code = p.waitExit(20000);
  if (out) *out = p.rest();
  return code ? *code : -1;
}

// Namespaces this test creates: "mcnet<pid>a" / "mcnet<pid>b".
std::string nsName(pid_t pid, char side) { return str("mcnet", pid, side); }

// Names of namespaces left by an earlier run that was killed (its pid no longer exists).
void removeStaleNamespaces(const std::string& ip) {
  std::string out;
  if (run({ip, "netns", "list"}, &out) != 0) return;
  std::istringstream lines(out);
  std::string line;
  std::regex re("^mcnet(\\d+)[ab]\\b");
  while (std::getline(lines, line)) {
    std::smatch m;
    if (!std::regex_search(line, m, re)) continue;
    pid_t pid = static_cast<pid_t>(std::stol(m[1]));
    if (pid != getpid() && kill(pid, 0) != 0 && errno == ESRCH) {
      const std::string ns = line.substr(0, line.find(' '));
      std::string pids;
      run({ip, "netns", "pids", ns}, &pids);  // the dead run's nodes, still inside
      std::istringstream in(pids);
      for (long p; in >> p;) kill(static_cast<pid_t>(p), SIGKILL);
      run({ip, "netns", "del", ns});
    }
  }
}

// Deletes the namespaces (and with them the veth pair) on every way out of the test:
// normal return, failed assertion, exception (destructor), SIGINT/SIGTERM/SIGHUP (the
// handler), and a later run's clean-up after SIGKILL (removeStaleNamespaces).
char g_ip[64];
char g_nsA[32], g_nsB[32];
volatile sig_atomic_t g_children[8];  // process groups of the nodes, killed by the handler
volatile sig_atomic_t g_childCount = 0;

void deleteNamespacesAsyncSafe() {
  for (const char* ns : {g_nsA, g_nsB}) {
    if (!*ns) continue;
    pid_t pid = fork();
    if (pid == 0) {
      int devnull = open("/dev/null", O_WRONLY);
      if (devnull >= 0) {
        dup2(devnull, 1);
        dup2(devnull, 2);
      }
      char netns[] = "netns", del[] = "del";
      char* argv[] = {g_ip, netns, del, const_cast<char*>(ns), nullptr};
      execv(g_ip, argv);
      _exit(127);
    }
    if (pid > 0) {
      int status = 0;
      waitpid(pid, &status, 0);
    }
  }
}

extern "C" void onFatalSignal(int sig) {
  for (int i = 0; i < g_childCount; ++i) kill(-static_cast<pid_t>(g_children[i]), SIGKILL);
  deleteNamespacesAsyncSafe();
  signal(sig, SIG_DFL);
  raise(sig);
}

class TwoHosts {
 public:
  TwoHosts(const std::string& ip, pid_t pid) : ip_(ip) {
    a_ = nsName(pid, 'a');
    b_ = nsName(pid, 'b');
    // A private /24 per run (the namespaces are private anyway; distinct for clarity).
    const int x = 64 + (pid >> 8) % 128, y = pid % 256;
    addrA_ = str("10.", x, ".", y, ".1");
    addrB_ = str("10.", x, ".", y, ".2");
    std::snprintf(g_ip, sizeof g_ip, "%s", ip.c_str());
    std::snprintf(g_nsA, sizeof g_nsA, "%s", a_.c_str());
    std::snprintf(g_nsB, sizeof g_nsB, "%s", b_.c_str());
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) signal(sig, onFatalSignal);
  }
  ~TwoHosts() {
    deleteNamespacesAsyncSafe();
    g_nsA[0] = g_nsB[0] = '\0';
    g_childCount = 0;
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) signal(sig, SIG_DFL);
  }

  // Creates both namespaces and the link; on failure returns the failing command's output.
  std::string setUp() {
    const std::string vethA = str("mcv", getpid(), "a"), vethB = str("mcv", getpid(), "b");
    std::vector<std::vector<std::string>> steps = {
        {ip_, "netns", "add", a_},
        {ip_, "netns", "add", b_},
        {ip_, "link", "add", vethA, "netns", a_, "type", "veth", "peer", "name", vethB, "netns", b_},
        {ip_, "-n", a_, "addr", "add", addrA_ + "/24", "dev", vethA},
        {ip_, "-n", b_, "addr", "add", addrB_ + "/24", "dev", vethB},
        {ip_, "-n", a_, "link", "set", vethA, "up"},
        {ip_, "-n", b_, "link", "set", vethB, "up"},
        {ip_, "-n", a_, "link", "set", "lo", "up"},
        {ip_, "-n", b_, "link", "set", "lo", "up"},
    };
    for (const auto& s : steps) {
      std::string out;
      if (run(s, &out) != 0) return str(join(s, " "), ": ", out);
    }
    return "";
  }

  // A process in namespace `ns` with its own host name and nothing but MODELCAP_MASTER.
  std::unique_ptr<Process> spawn(const std::string& ns, const std::string& hostName,
                                 std::vector<std::string> argv, const std::string& master) {
    std::vector<std::string> full{ip_, "netns", "exec", ns};
    full.insert(full.end(), argv.begin(), argv.end());
    std::vector<std::string> env;
    if (!master.empty()) env.push_back("MODELCAP_MASTER=" + master);
    auto proc = std::make_unique<Process>(full, env, [hostName] {
      for (const char* v : {"MODELCAP_HOST", "MODELCAP_BIND", "MODELCAP_TRANSPORT"})
        unsetenv(v);
      // Another machine: another host name, hence another host id (no IPC shortcut).
      if (unshare(CLONE_NEWUTS) != 0) return false;
      return sethostname(hostName.data(), hostName.size()) == 0;
    });
    if (proc->pid() > 0 && g_childCount < 8) {
      g_children[g_childCount] = proc->pid();
      g_childCount = g_childCount + 1;
    }
    return proc;
  }

  const std::string& a() const { return a_; }
  const std::string& b() const { return b_; }
  const std::string& addrA() const { return addrA_; }

 private:
  std::string ip_, a_, b_, addrA_, addrB_;
};

std::string skipReason(const std::string& ip) {
  if (ip.empty()) return "no `ip` binary (iproute2) found";
  if (geteuid() != 0) return "needs root to create network namespaces";
  if (!hasCapability(12)) return "needs CAP_NET_ADMIN to create network namespaces";
  if (!hasCapability(21)) return "needs CAP_SYS_ADMIN to enter namespaces";
  return "";
}

TEST(NetNamespaces, TwoHostsNeedNothingButTheMasterAddress) {
  const std::string ip = findIp();
  if (std::string why = skipReason(ip); !why.empty()) GTEST_SKIP() << why;
  removeStaleNamespaces(ip);

  TwoHosts net(ip, getpid());
  if (std::string err = net.setUp(); !err.empty()) {
    GTEST_SKIP() << "cannot create network namespaces here: " << err;
  }
  const int n = 5000;
  const std::string hostA = str("mcA", getpid()), hostB = str("mcB", getpid());

  // Machine A: the master on an ephemeral port of its lab address, then the publisher.
  auto master = net.spawn(net.a(), hostA,
                          {binPath("modelcap"), "master", "--master", "tcp://" + net.addrA() + ":*"}, "");
  auto line = master->waitForPrefix("modelcap master: listening on ", kStartMs);
  ASSERT_TRUE(line) << master->rest();
  const std::string address = line->substr(line->rfind(' ') + 1);
  ASSERT_EQ(address.rfind("tcp://" + net.addrA() + ":", 0), 0u) << address;

  // Machine B: the subscriber, started first.
  auto listener = net.spawn(net.b(), hostB,
                            {binPath("modelcap-test-listener"), "--name", "listener", "--param",
                             str("expect=", n), "--param", "show_publisher=true"},
                            address);
  ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs)) << listener->rest();
  auto talker = net.spawn(net.a(), hostA,
                          {binPath("modelcap-test-talker"), "--name", "talker", "--param",
                           str("count=", n), "--param", "size=256"},
                          address);

  auto from = listener->waitForPrefix("publisher ", 30000);
  ASSERT_TRUE(from) << listener->rest() << talker->rest();
  // The publisher advertised its address on the route to the master, not loopback.
  EXPECT_NE(from->find("tcp=tcp://" + net.addrA() + ":"), std::string::npos) << *from;
  EXPECT_NE(from->find(hostA), std::string::npos) << *from;

  auto done = listener->waitForPrefix("done", 60000);
  ASSERT_TRUE(done) << listener->rest() << talker->rest();
  std::smatch m;
  ASSERT_TRUE(std::regex_search(*done, m, std::regex("done received=(\\d+) inorder=(\\d) gaps=(\\d+)")))
      << *done;
  EXPECT_EQ(std::stol(m[1]), n);
  EXPECT_EQ(m[2], "1") << "messages out of order";
  EXPECT_EQ(std::stol(m[3]), 0);
  EXPECT_EQ(talker->waitExit(20000), 0) << talker->rest();
  EXPECT_EQ(listener->waitExit(20000), 0) << listener->rest();
  master->signal(SIGTERM);
  EXPECT_TRUE(master->waitExit(10000).has_value());
}

}  // namespace
}  // namespace modelcap
