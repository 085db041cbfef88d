#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sys/stat.h>

#include "internal.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::internal {

int64_t steadyNowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

int64_t wallNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

uint64_t randomId() {
  static std::mutex m;
  static std::mt19937_64 rng([] {
    std::random_device rd;
    std::seed_seq seq{rd(), rd(), rd(), rd(), static_cast<unsigned>(getpid())};
    return std::mt19937_64(seq);
  }());
  std::lock_guard<std::mutex> lock(m);
  uint64_t v = 0;
  while (v == 0) v = rng();
  return v;
}

std::string hostName() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "localhost";
  return buf;
}

const std::string& hostId() {
  static const std::string id = [] {
    std::string boot;
    std::ifstream in("/proc/sys/kernel/random/boot_id");
    std::getline(in, boot);
    return str(hostName(), ":", boot.substr(0, 8), ":", getuid(), ":", ipcDir());
  }();
  return id;
}

std::string ipcDir() {
  if (const char* env = std::getenv("MODELCAP_IPC_DIR"); env && *env) return env;
  return str("/tmp/modelcap-", getuid());
}

std::string subscriberToken(uint64_t id) {
  std::string t(1, kTokenPrefix);
  t += "sub:";
  t += std::to_string(id);
  return t;
}

Wakeup::Wakeup() {
  if (pipe2(fds_, O_NONBLOCK | O_CLOEXEC) != 0) {
    checkFailed(__FILE__, __LINE__, "pipe2", std::strerror(errno));
  }
}
Wakeup::~Wakeup() {
  close(fds_[0]);
  close(fds_[1]);
}
void Wakeup::notify() {
  char c = 1;
  ssize_t n = write(fds_[1], &c, 1);
  (void)n;  // a full pipe already means "wake up"
}
void Wakeup::drain() {
  char buf[256];
  while (read(fds_[0], buf, sizeof buf) > 0) {
  }
}

MasterClient::MasterClient(zmq::context_t& ctx, std::string address, msgs::NodeInfo node,
                           int heartbeatMs, Handlers handlers)
    : ctx_(ctx),
      address_(std::move(address)),
      node_(std::move(node)),
      heartbeatMs_(heartbeatMs),
      handlers_(std::move(handlers)) {
  dealer_ = std::make_unique<zmq::socket_t>(ctx_, zmq::socket_type::dealer);
  dealer_->set(zmq::sockopt::linger, 200);
  dealer_->set(zmq::sockopt::immediate, 1);  // no queueing towards a master that is down
  dealer_->set(zmq::sockopt::sndhwm, 1000);
  dealer_->set(zmq::sockopt::reconnect_ivl, 50);
  dealer_->set(zmq::sockopt::reconnect_ivl_max, 500);
  dealer_->connect(address_);  // throws on a malformed address, reported by the caller
  // The thread must not take the process's signals: they belong to the node's loop.
  sigset_t all, old;
  sigfillset(&all);
  pthread_sigmask(SIG_BLOCK, &all, &old);
  thread_ = std::thread([this] { run(); });
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
}

MasterClient::~MasterClient() { stop(); }

void MasterClient::stop() {
  if (stop_.exchange(true)) return;
  wake_.notify();
  if (thread_.joinable()) thread_.join();
  dealer_.reset();
}

Result<msgs::MasterReply> MasterClient::request(msgs::MasterRequest request, int timeoutMs) {
  auto promise = std::make_shared<std::promise<Result<msgs::MasterReply>>>();
  auto future = promise->get_future();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    request.set_request_id(nextId_++);
    queue_.push_back({std::move(request), steadyNowMs() + timeoutMs, -1, promise});
  }
  wake_.notify();
  // The thread answers every request by its deadline; the margin covers scheduling.
  if (future.wait_for(std::chrono::milliseconds(timeoutMs + 2000)) != std::future_status::ready) {
    return timeoutError(str("no answer from the master at ", address_));
  }
  return future.get();
}

void MasterClient::post(msgs::MasterRequest request) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    request.set_request_id(nextId_++);
    queue_.push_back({std::move(request), steadyNowMs() + 500, -1, nullptr});
  }
  wake_.notify();
}

bool MasterClient::trySend(const msgs::MasterRequest& request) {
  std::string bytes;
  request.SerializeToString(&bytes);
  try {
    return dealer_->send(zmq::buffer(bytes), zmq::send_flags::dontwait).has_value();
  } catch (const zmq::error_t&) {
    return false;
  }
}

void MasterClient::reregister(int64_t now) {
  if (node_.name().empty() || now - lastReregisterMs_ < 200) return;
  lastReregisterMs_ = now;
  std::vector<msgs::MasterRequest> requests;
  msgs::MasterRequest reg;
  *reg.mutable_register_node()->mutable_node() = node_;
  requests.push_back(reg);
  if (handlers_.registrations) {
    for (auto& r : handlers_.registrations()) requests.push_back(std::move(r));
  }
  for (auto& r : requests) {
    r.set_request_id(nextId_++);
    Pending p{r, now + 5000, now, nullptr};
    trySend(r);
    pending_[r.request_id()] = std::move(p);
  }
}

void MasterClient::run() {
  int64_t nextHeartbeat = 0;
  int64_t lostCheck = steadyNowMs();
  while (!stop_.load()) {
    int64_t now = steadyNowMs();
    int timeout = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(nextHeartbeat - now, 50)));
    zmq::pollitem_t items[] = {{dealer_->handle(), 0, ZMQ_POLLIN, 0},
                               {nullptr, wake_.fd(), ZMQ_POLLIN, 0}};
    int rc = zmq_poll(items, 2, timeout);
    if (rc < 0 && zmq_errno() != EINTR) break;
    now = steadyNowMs();
    if (items[1].revents & ZMQ_POLLIN) wake_.drain();
    {
      std::deque<Pending> fresh;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        fresh.swap(queue_);
      }
      for (auto& p : fresh) {
        if (trySend(p.request)) p.lastSentMs = now;
        pending_[p.request.request_id()] = std::move(p);
      }
    }
    // Replies and events.
    while (true) {
      zmq::message_t msg;
      auto got = dealer_->recv(msg, zmq::recv_flags::dontwait);
      if (!got) break;
      msgs::MasterReply reply;
      if (!reply.ParseFromArray(msg.data(), static_cast<int>(msg.size()))) continue;
      lastReplyMs_ = now;
      if (!connected_.exchange(true) && everConnected_ && handlers_.log) {
        handlers_.log(false, str("master at ", address_, " is back"));
      }
      everConnected_ = true;
      if (reply.master_instance() != masterInstance_) {
        masterInstance_ = reply.master_instance();
      }
      if (reply.reregister()) reregister(now);
      if (reply.request_id() == 0) {
        if (handlers_.onEvent) handlers_.onEvent(reply);
        continue;
      }
      auto it = pending_.find(reply.request_id());
      if (it == pending_.end()) {
        // The answer to a request that timed out: its matches still hold (a publisher learns
        // of its subscribers late rather than never).
        if (handlers_.onEvent && reply.ok() && reply.body_case() == msgs::MasterReply::kMatches) {
          handlers_.onEvent(reply);
        }
        continue;
      }
      if (it->second.promise) {
        it->second.promise->set_value(reply);
      } else if (handlers_.onEvent && reply.ok()) {
        handlers_.onEvent(reply);  // replies to re-registration carry matches
      }
      pending_.erase(it);
    }
    // Resend unanswered requests (all are idempotent), time out old ones.
    for (auto it = pending_.begin(); it != pending_.end();) {
      Pending& p = it->second;
      if (now >= p.deadlineMs) {
        if (p.promise) {
          p.promise->set_value(timeoutError(
              str("the master at ", address_, " did not answer (is `modelcap master` running? "
                  "set --master or MODELCAP_MASTER)")));
        }
        it = pending_.erase(it);
        continue;
      }
      if (p.lastSentMs < 0 || now - p.lastSentMs >= 300) {
        if (trySend(p.request)) p.lastSentMs = now;
      }
      ++it;
    }
    // Heartbeats.
    if (!node_.name().empty() && now >= nextHeartbeat) {
      nextHeartbeat = now + heartbeatMs_;
      msgs::MasterRequest hb;
      hb.set_request_id(nextId_++);
      auto* h = hb.mutable_heartbeat();
      h->set_name(node_.name());
      h->set_instance(node_.instance());
      if (handlers_.fillHeartbeat) handlers_.fillHeartbeat(*h);
      trySend(hb);
    }
    // Loss of the master.
    if (!node_.name().empty() && now - lostCheck >= 100) {
      lostCheck = now;
      const int64_t last = lastReplyMs_.load();
      int64_t silence = last < 0 ? -1 : now - last;
      if (connected_.load() && silence > std::max(3 * heartbeatMs_, 600)) {
        connected_ = false;
        if (handlers_.log) {
          handlers_.log(true, str("lost the master at ", address_,
                                  "; data keeps flowing, the node re-registers when it is back"));
        }
      }
    }
  }
  for (auto& [id, p] : pending_) {
    if (p.promise) p.promise->set_value(unavailable("the node is shutting down"));
  }
  pending_.clear();
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& p : queue_) {
    if (p.promise) p.promise->set_value(unavailable("the node is shutting down"));
  }
  queue_.clear();
}

}  // namespace modelcap::internal

#include "modelcap/graph/master.hpp"

namespace modelcap {

Result<msgs::GraphState> queryMaster(const std::string& address, int timeoutMs) {
  zmq::context_t ctx(1);
  std::unique_ptr<internal::MasterClient> client;
  try {
    client = std::make_unique<internal::MasterClient>(ctx, address, msgs::NodeInfo(), 1000,
                                                      internal::MasterClient::Handlers());
  } catch (const zmq::error_t& e) {
    return invalidArgument(str("invalid master address '", address, "': ", e.what(),
                               " (use tcp://HOST:PORT or ipc://PATH)"));
  }
  msgs::MasterRequest q;
  q.mutable_graph_query();
  auto reply = client->request(q, timeoutMs);
  client->stop();
  if (!reply) {
    return unavailable(str("cannot reach the master at ", address,
                           ": is `modelcap master` running? (point to it with --master or "
                           "MODELCAP_MASTER)"));
  }
  if (!reply->ok()) return internalError(str("the master answered: ", reply->error()));
  return reply->graph();
}

}  // namespace modelcap
