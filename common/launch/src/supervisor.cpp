#include "modelcap/launch/supervisor.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <iostream>
#include <memory>

#include "modelcap/core/strings.hpp"

extern char** environ;

namespace modelcap {
namespace internal {
namespace {

using Clock = std::chrono::steady_clock;

volatile sig_atomic_t gSignalCount = 0;
int gSignalPipeWrite = -1;

void onSignal(int) {
  const int saved = errno;
  gSignalCount = gSignalCount + 1;
  if (gSignalPipeWrite >= 0) {
    char c = 1;
    [[maybe_unused]] ssize_t n = ::write(gSignalPipeWrite, &c, 1);
  }
  errno = saved;
}

// Installs SIGINT/SIGTERM handlers and a self-pipe for the lifetime of the object.
class SignalScope {
 public:
  explicit SignalScope(bool enable) : enabled_(enable) {
    if (!enabled_) return;
    if (::pipe2(pipe_, O_CLOEXEC | O_NONBLOCK) != 0) {
      enabled_ = false;
      return;
    }
    gSignalCount = 0;
    gSignalPipeWrite = pipe_[1];
    struct sigaction sa {};
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    ::sigaction(SIGINT, &sa, &oldInt_);
    ::sigaction(SIGTERM, &sa, &oldTerm_);
  }
  ~SignalScope() {
    if (!enabled_) return;
    ::sigaction(SIGINT, &oldInt_, nullptr);
    ::sigaction(SIGTERM, &oldTerm_, nullptr);
    gSignalPipeWrite = -1;
    ::close(pipe_[0]);
    ::close(pipe_[1]);
  }
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;
  int readFd() const { return enabled_ ? pipe_[0] : -1; }
  int count() const { return enabled_ ? static_cast<int>(gSignalCount) : 0; }
  void drain() const {
    char buf[64];
    while (enabled_ && ::read(pipe_[0], buf, sizeof buf) > 0) {
    }
  }

 private:
  bool enabled_;
  int pipe_[2] = {-1, -1};
  struct sigaction oldInt_ {};
  struct sigaction oldTerm_ {};
};

struct Child {
  std::string name;
  std::vector<std::string> argv;
  std::vector<std::string> envp;  // full environment, "K=V"
  RespawnPolicy respawn;
  bool required = false;
  bool isMaster = false;
  pid_t pid = -1;
  int outFd = -1;
  int errFd = -1;
  std::string outBuf;
  std::string errBuf;
  int restarts = 0;
  double nextDelaySec = 0;
  bool pendingRestart = false;
  Clock::time_point restartAt;
  bool done = false;  // ended for good
  int lastExit = 0;
  int starts = 0;
};

std::vector<std::string> makeEnv(const std::vector<std::pair<std::string, std::string>>& add) {
  std::vector<std::string> env;
  for (char** e = environ; e && *e; ++e) {
    std::string kv(*e);
    std::string key = kv.substr(0, kv.find('='));
    bool overridden = std::any_of(add.begin(), add.end(), [&](auto& p) { return p.first == key; });
    if (!overridden) env.push_back(kv);
  }
  for (const auto& [k, v] : add) env.push_back(k + "=" + v);
  return env;
}

void closeFd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

class Supervisor {
 public:
  Supervisor(const RunOptions& o) : opts_(o), signals_(o.handleSignals) {
    out_ = o.out ? o.out : &std::cout;
    err_ = o.err ? o.err : out_;
  }
  int run(const LaunchPlan& plan);

 private:
  Status spawn(Child& c);
  void pump(Clock::time_point deadline);
  void readFd(Child& c, bool isErr);
  void flushPartial(Child& c, bool isErr);
  void reapAll();
  void onExit(Child& c, int status);
  void shutdown();
  bool stopRequested() const {
    return (opts_.stopRequested && opts_.stopRequested->load()) || signals_.count() > 0;
  }
  void log(const std::string& line) {
    if (!opts_.logEvents) return;
    *out_ << "[launch] " << line << '\n';
    out_->flush();
  }
  void event(LaunchEvent::Kind kind, const Child& c, int exitCode = 0, int sig = 0,
             double delay = 0) {
    if (!opts_.onEvent) return;
    LaunchEvent e;
    e.kind = kind;
    e.node = c.name;
    e.pid = c.pid;
    e.exitCode = exitCode;
    e.signal = sig;
    e.delaySec = delay;
    e.time = Clock::now();
    opts_.onEvent(e);
  }
  bool anyRunning() const {
    return std::any_of(children_.begin(), children_.end(),
                       [](const std::unique_ptr<Child>& c) { return c->pid > 0; });
  }

  const RunOptions& opts_;
  SignalScope signals_;
  std::ostream* out_;
  std::ostream* err_;
  std::vector<std::unique_ptr<Child>> children_;  // start order; the master first
  bool shuttingDown_ = false;
  bool waitingForMaster_ = false;
  bool requiredEnded_ = false;
  int requiredExit_ = 0;
};

Status Supervisor::spawn(Child& c) {
  int outP[2], errP[2], execP[2];
  if (::pipe2(outP, O_CLOEXEC) != 0) return internalError(str("pipe: ", std::strerror(errno)));
  if (::pipe2(errP, O_CLOEXEC) != 0) {
    ::close(outP[0]);
    ::close(outP[1]);
    return internalError(str("pipe: ", std::strerror(errno)));
  }
  if (::pipe2(execP, O_CLOEXEC) != 0) {
    for (int fd : {outP[0], outP[1], errP[0], errP[1]}) ::close(fd);
    return internalError(str("pipe: ", std::strerror(errno)));
  }
  int devNull = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  std::vector<char*> argv, envp;
  for (auto& a : c.argv) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (auto& e : c.envp) envp.push_back(e.data());
  envp.push_back(nullptr);
  const pid_t parent = ::getpid();

  const pid_t pid = ::fork();
  if (pid == 0) {
    // Child: only async-signal-safe calls until exec.
    ::setpgid(0, 0);
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);
    if (devNull >= 0) ::dup2(devNull, 0);
    ::dup2(outP[1], 1);
    ::dup2(errP[1], 2);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    sigemptyset(&dfl.sa_mask);
    for (int s : {SIGINT, SIGTERM, SIGPIPE, SIGCHLD, SIGHUP, SIGQUIT})
      ::sigaction(s, &dfl, nullptr);
    ::execve(argv[0], argv.data(), envp.data());
    int e = errno;
    [[maybe_unused]] ssize_t n = ::write(execP[1], &e, sizeof e);
    ::_exit(127);
  }
  const int forkErrno = errno;
  if (devNull >= 0) ::close(devNull);
  ::close(outP[1]);
  ::close(errP[1]);
  ::close(execP[1]);
  if (pid < 0) {
    for (int fd : {outP[0], errP[0], execP[0]}) ::close(fd);
    return internalError(str("fork: ", std::strerror(forkErrno)));
  }
  ::setpgid(pid, pid);  // also here, so signals to the group work even before exec
  int execErrno = 0;
  ssize_t n;
  do {
    n = ::read(execP[0], &execErrno, sizeof execErrno);
  } while (n < 0 && errno == EINTR);
  ::close(execP[0]);
  if (n == static_cast<ssize_t>(sizeof execErrno)) {
    int st;
    while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
    }
    ::close(outP[0]);
    ::close(errP[0]);
    return failedPrecondition(str("cannot run '", c.argv[0], "': ", std::strerror(execErrno)));
  }
  ::fcntl(outP[0], F_SETFL, ::fcntl(outP[0], F_GETFL) | O_NONBLOCK);
  ::fcntl(errP[0], F_SETFL, ::fcntl(errP[0], F_GETFL) | O_NONBLOCK);
  c.pid = pid;
  c.outFd = outP[0];
  c.errFd = errP[0];
  c.outBuf.clear();
  c.errBuf.clear();
  ++c.starts;
  log(str("started ", c.name, " (pid ", pid, ")"));
  event(LaunchEvent::Kind::kStarted, c);
  return Status::ok();
}

void Supervisor::flushPartial(Child& c, bool isErr) {
  std::string& buf = isErr ? c.errBuf : c.outBuf;
  if (buf.empty()) return;
  std::ostream& os = isErr ? *err_ : *out_;
  os << '[' << c.name << "] " << buf << '\n';
  os.flush();
  buf.clear();
}

void Supervisor::readFd(Child& c, bool isErr) {
  int& fd = isErr ? c.errFd : c.outFd;
  std::string& buf = isErr ? c.errBuf : c.outBuf;
  std::ostream& os = isErr ? *err_ : *out_;
  char chunk[4096];
  while (fd >= 0) {
    ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) break;  // EAGAIN: nothing more for now
    if (n == 0) {      // end of file
      flushPartial(c, isErr);
      closeFd(fd);
      break;
    }
    buf.append(chunk, static_cast<size_t>(n));
    size_t start = 0;
    bool wrote = false;
    for (size_t nl; (nl = buf.find('\n', start)) != std::string::npos; start = nl + 1) {
      os << '[' << c.name << "] ";
      os.write(buf.data() + start, static_cast<std::streamsize>(nl - start));
      os << '\n';
      wrote = true;
    }
    buf.erase(0, start);
    if (wrote) os.flush();
  }
}

void Supervisor::onExit(Child& c, int status) {
  // The process is gone: whatever it wrote is in the pipes. Take all of it, then close.
  readFd(c, false);
  readFd(c, true);
  flushPartial(c, false);
  flushPartial(c, true);
  closeFd(c.outFd);
  closeFd(c.errFd);
  if (c.pid > 0) ::kill(-c.pid, SIGKILL);  // leftovers of its process group, if any
  int code = 0, sig = 0;
  if (WIFEXITED(status)) {
    code = WEXITSTATUS(status);
    log(str(c.name, " exited with code ", code));
  } else if (WIFSIGNALED(status)) {
    sig = WTERMSIG(status);
    code = 128 + sig;
    log(str(c.name, " was killed by signal ", sig, " (", strsignal(sig), ")"));
  }
  event(LaunchEvent::Kind::kExited, c, code, sig);
  c.pid = -1;
  c.lastExit = code;
  if (shuttingDown_ || (c.isMaster && waitingForMaster_)) {
    c.done = true;  // a master that dies before it ever answered is not restarted
    return;
  }
  if (c.respawn.enabled && (c.respawn.maxRestarts < 0 || c.restarts < c.respawn.maxRestarts)) {
    c.pendingRestart = true;
    const double delay = c.nextDelaySec;
    c.restartAt = Clock::now() +
                  std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(delay));
    c.nextDelaySec = std::min(c.nextDelaySec * c.respawn.backoff, c.respawn.maxDelaySec);
    log(str("restarting ", c.name, " in ", delay, " s (restart ", c.restarts + 1, " of ",
            c.respawn.maxRestarts < 0 ? std::string("unlimited") : str(c.respawn.maxRestarts),
            ")"));
    event(LaunchEvent::Kind::kRespawnWait, c, code, sig, delay);
    return;
  }
  c.done = true;
  if (c.respawn.enabled) {
    log(str(c.name, " stays down: it was restarted ", c.restarts, " times (max_restarts ",
            c.respawn.maxRestarts, ")"));
  }
  if (c.required && !requiredEnded_) {
    requiredEnded_ = true;
    requiredExit_ = code;
    log(str("required node ", c.name, " ended: stopping the launch"));
  }
}

void Supervisor::reapAll() {
  for (auto& c : children_) {
    if (c->pid <= 0) continue;
    int status = 0;
    pid_t r = ::waitpid(c->pid, &status, WNOHANG);
    if (r == c->pid) onExit(*c, status);
  }
}

void Supervisor::pump(Clock::time_point deadline) {
  std::vector<pollfd> fds;
  std::vector<std::pair<Child*, bool>> owners;
  if (signals_.readFd() >= 0) {
    fds.push_back({signals_.readFd(), POLLIN, 0});
    owners.emplace_back(nullptr, false);
  }
  for (auto& c : children_) {
    if (c->outFd >= 0) {
      fds.push_back({c->outFd, POLLIN, 0});
      owners.emplace_back(c.get(), false);
    }
    if (c->errFd >= 0) {
      fds.push_back({c->errFd, POLLIN, 0});
      owners.emplace_back(c.get(), true);
    }
  }
  auto now = Clock::now();
  auto wait = std::min<Clock::duration>(deadline - now, std::chrono::milliseconds(50));
  for (auto& c : children_)
    if (c->pendingRestart) wait = std::min<Clock::duration>(wait, c->restartAt - now);
  int ms = static_cast<int>(std::chrono::ceil<std::chrono::milliseconds>(wait).count());
  ms = std::max(ms, 0);
  int r = ::poll(fds.data(), fds.size(), ms);
  if (r > 0) {
    for (size_t i = 0; i < fds.size(); ++i) {
      if (!fds[i].revents) continue;
      if (!owners[i].first)
        signals_.drain();
      else
        readFd(*owners[i].first, owners[i].second);
    }
  }
  reapAll();
}

void Supervisor::shutdown() {
  shuttingDown_ = true;
  for (auto& c : children_) {
    if (c->pendingRestart) {
      c->pendingRestart = false;
      c->done = true;
    }
  }
  const int signalsAtStart = signals_.count();
  const auto timeout = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(std::max(0.0, opts_.shutdownTimeoutSec)));
  // Reverse start order; the master was started first, so it stops last.
  for (auto it = children_.rbegin(); it != children_.rend(); ++it) {
    Child& c = **it;
    if (c.pid <= 0) continue;
    log(str("stopping ", c.name, " (SIGINT)"));
    event(LaunchEvent::Kind::kStopping, c);
    ::kill(-c.pid, SIGINT);
    const auto deadline = Clock::now() + timeout;
    while (c.pid > 0 && Clock::now() < deadline && signals_.count() <= std::max(1, signalsAtStart))
      pump(deadline);
    if (c.pid > 0) {
      log(str(c.name, " did not stop within ", opts_.shutdownTimeoutSec, " s: SIGKILL"));
      event(LaunchEvent::Kind::kKilled, c);
      ::kill(-c.pid, SIGKILL);
      while (c.pid > 0) pump(Clock::now() + std::chrono::milliseconds(50));
    }
  }
  while (anyRunning()) pump(Clock::now() + std::chrono::milliseconds(50));
}

int Supervisor::run(const LaunchPlan& plan) {
  const std::string& machine = opts_.machine;
  if (!machine.empty() && !plan.findMachine(machine)) {
    std::vector<std::string> names;
    for (const auto& m : plan.machines) names.push_back(m.name);
    *err_ << "[launch] error: unknown machine '" << machine << "'; the file declares: "
          << (names.empty() ? std::string("no machines") : join(names, ", ")) << "\n";
    return 1;
  }
  const auto nodes = selectNodes(plan, machine);
  for (const NodeSpec* n : nodes) {
    if (n->executablePath.empty()) {
      *err_ << "[launch] error: " << n->location.str() << ": executable '" << n->executable
            << "' of node '" << n->name << "' not found; nothing was started\n";
      return 1;
    }
  }

  // The master, where the file puts it, when none answers.
  if (masterRunsHere(plan, machine) && !(opts_.masterReachable && opts_.masterReachable())) {
    bool started = false;
    if (!opts_.masterCommand.empty()) {
      auto c = std::make_unique<Child>();
      c->name = "master";
      c->isMaster = true;
      c->argv = opts_.masterCommand;
      c->envp = makeEnv({{"MODELCAP_MASTER", plan.master.address}});
      c->respawn = {true, 0.5, 2.0, 10.0, -1};
      c->nextDelaySec = c->respawn.delaySec;
      Status s = spawn(*c);
      if (!s.isOk()) {
        *err_ << "[launch] error: cannot start the master: " << s.message() << "\n";
        return 1;
      }
      children_.push_back(std::move(c));
      started = true;
    } else if (opts_.startMaster) {
      Status s = opts_.startMaster();
      if (!s.isOk()) {
        *err_ << "[launch] error: cannot start the master: " << s.message() << "\n";
        return 1;
      }
      started = true;
    } else {
      log(str("no master reachable at ", plan.master.address, " and none to start"));
    }
    if (started && opts_.masterReachable) {
      const auto deadline =
          Clock::now() + std::chrono::duration_cast<Clock::duration>(
                             std::chrono::duration<double>(opts_.masterStartTimeoutSec));
      waitingForMaster_ = true;
      while (!opts_.masterReachable()) {
        const bool masterDied = !children_.empty() && children_[0]->done;
        if (masterDied || Clock::now() >= deadline || stopRequested()) {
          if (!stopRequested())
            *err_ << "[launch] error: the master did not come up at " << plan.master.address
                  << (masterDied ? " (it exited)" : " in time") << "\n";
          shutdown();
          return stopRequested() ? 0 : 1;
        }
        pump(std::min(deadline, Clock::now() + std::chrono::milliseconds(10)));
      }
      waitingForMaster_ = false;
      log(str("master is up at ", plan.master.address));
    }
  }

  for (const NodeSpec* n : nodes) {
    auto c = std::make_unique<Child>();
    c->name = n->name;
    c->argv = n->argv;
    c->argv[0] = n->executablePath;
    c->envp = makeEnv(n->env);
    c->respawn = n->respawn;
    c->nextDelaySec = n->respawn.delaySec;
    c->required = n->required;
    Status s = spawn(*c);
    if (!s.isOk()) {
      *err_ << "[launch] error: " << n->location.str() << ": cannot start node '" << n->name
            << "': " << s.message() << "\n";
      shutdown();
      return 1;
    }
    children_.push_back(std::move(c));
    if (stopRequested()) break;
  }

  const bool haveNodes = !nodes.empty();
  int rc = 0;
  while (true) {
    if (stopRequested()) {
      log("stop requested: shutting down");
      rc = 0;
      break;
    }
    if (requiredEnded_) {
      rc = requiredExit_;
      break;
    }
    bool allDone = haveNodes;
    bool anyFailed = false;
    for (auto& c : children_) {
      if (c->isMaster) continue;
      if (!c->done) allDone = false;
      if (c->done && c->lastExit != 0) anyFailed = true;
    }
    if (allDone) {
      log("every node has ended");
      rc = anyFailed ? 1 : 0;
      break;
    }
    const auto now = Clock::now();
    for (auto& c : children_) {
      if (!c->pendingRestart || c->restartAt > now) continue;
      c->pendingRestart = false;
      ++c->restarts;
      Status s = spawn(*c);
      if (!s.isOk()) {
        log(str("cannot restart ", c->name, ": ", s.message()));
        onExit(*c, 127 << 8);  // as if it had exited with 127
      }
    }
    pump(Clock::now() + std::chrono::milliseconds(50));
  }
  shutdown();
  return rc;
}

}  // namespace
}  // namespace internal

int runLaunch(const LaunchPlan& plan, const RunOptions& options) {
  internal::Supervisor s(options);
  return s.run(plan);
}

}  // namespace modelcap
