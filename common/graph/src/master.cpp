#include "modelcap/graph/master.hpp"

#include <zmq.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <random>

#include "graph.pb.h"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/registry.hpp"

namespace modelcap {

std::string masterAddress(const std::string& flag) {
  if (!flag.empty()) return flag;
  if (const char* env = std::getenv("MODELCAP_MASTER"); env && *env) return env;
  return kDefaultMasterAddress;
}

namespace {

int64_t steadyMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void sendAll(zmq::socket_t& router, const std::vector<Outgoing>& out) {
  for (const auto& o : out) {
    std::string bytes;
    o.reply.SerializeToString(&bytes);
    try {
      router.send(zmq::buffer(o.peer), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
      router.send(zmq::buffer(bytes), zmq::send_flags::dontwait);
    } catch (const zmq::error_t&) {
      // The peer is gone (or its queue is full); it will re-register when it comes back.
    }
  }
}

}  // namespace

Status runMaster(const MasterOptions& options, const std::atomic<bool>& stop,
                 const std::function<void(const std::string&)>& onBound) {
  zmq::context_t ctx(1);
  zmq::socket_t router(ctx, zmq::socket_type::router);
  router.set(zmq::sockopt::linger, 0);
  router.set(zmq::sockopt::sndhwm, 100000);
  router.set(zmq::sockopt::rcvhwm, 100000);
  // A peer that sends more than this in one message is disconnected by ZeroMQ before it is
  // buffered: the largest real request (an advertisement with its type's descriptor set) is
  // tens of KiB.
  router.set(zmq::sockopt::maxmsgsize, int64_t{kMasterMaxRequestBytes});
  try {
    router.bind(options.address);
  } catch (const zmq::error_t& e) {
    return unavailable(str("cannot bind the master to '", options.address, "': ", e.what(),
                           e.num() == EADDRINUSE
                               ? " (is another master running there? pick another address "
                                 "with --master or MODELCAP_MASTER)"
                               : " (check the address: tcp://HOST:PORT or ipc://PATH)"));
  }
  const std::string bound = router.get(zmq::sockopt::last_endpoint);
  std::random_device rd;
  const uint64_t instance = (uint64_t{rd()} << 32) ^ rd() ^ static_cast<uint64_t>(steadyMs());
  Registry registry(instance);
  if (onBound) onBound(bound);

  int64_t lastExpire = steadyMs();
  while (!stop.load()) {
    zmq::pollitem_t items[] = {{router.handle(), 0, ZMQ_POLLIN, 0}};
    int rc = zmq_poll(items, 1, options.expireCheckMs);
    if (rc < 0) {
      if (zmq_errno() == EINTR) continue;
      return internalError(str("master poll failed: ", zmq_strerror(zmq_errno())));
    }
    // Drain everything that is waiting, then check liveness. A ZeroMQ message arrives whole,
    // so every frame of it is read without waiting; a request is exactly [peer, body], and
    // anything else (a raw-TCP peer speaking ZMTP 1.0 with random flags, a DEALER sending
    // several frames) is answered with an error and never blocks the loop.
    while (true) {
      std::vector<zmq::message_t> frames;
      try {
        zmq::message_t frame;
        if (!router.recv(frame, zmq::recv_flags::dontwait)) break;
        bool more = frame.more();
        frames.push_back(std::move(frame));
        while (more) {
          zmq::message_t next;
          if (!router.recv(next, zmq::recv_flags::dontwait)) break;
          more = next.more();
          frames.push_back(std::move(next));
        }
      } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) break;  // a signal: the outer loop checks `stop`
        return internalError(str("master receive failed: ", e.what()));
      }
      if (frames.size() < 2) continue;  // no reply address: nothing to answer
      const std::string peer = frames[0].to_string();
      if (frames.size() != 2) {
        msgs::MasterReply reply;
        reply.set_ok(false);
        reply.set_master_instance(instance);
        reply.set_error(str("the master expects one frame per request, got ", frames.size() - 1,
                            " (is this a modelcap client?)"));
        sendAll(router, {{peer, reply}});
        continue;
      }
      const zmq::message_t& body = frames[1];
      msgs::MasterRequest request;
      std::vector<Outgoing> out;
      if (!request.ParseFromArray(body.data(), static_cast<int>(body.size()))) {
        msgs::MasterReply reply;
        reply.set_ok(false);
        reply.set_master_instance(instance);
        reply.set_error("the master could not parse this request (a different modelcap version?)");
        out.push_back({peer, reply});
      } else {
        out = registry.handle(peer, request, steadyMs());
        if (options.verbose && request.body_case() != msgs::MasterRequest::kHeartbeat &&
            request.body_case() != msgs::MasterRequest::kGraphQuery) {
          std::fprintf(stderr, "[master] %s\n", request.ShortDebugString().substr(0, 200).c_str());
        }
      }
      sendAll(router, out);
    }
    int64_t now = steadyMs();
    if (now - lastExpire >= options.expireCheckMs) {
      lastExpire = now;
      auto out = registry.expire(now);
      sendAll(router, out);
    }
  }
  return Status::ok();
}

MasterThread::MasterThread(const std::string& address) {
  std::promise<std::string> bound;
  auto f = bound.get_future();
  thread_ = std::thread([this, address, &bound] {
    MasterOptions o;
    o.address = address;
    bool told = false;
    status_ = runMaster(o, stop_, [&](const std::string& ep) {
      told = true;
      bound.set_value(ep);
    });
    if (!told) bound.set_value("");
  });
  address_ = f.get();
  if (address_.empty()) {
    thread_.join();  // runMaster returned: status_ says why
  }
}

MasterThread::~MasterThread() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

}  // namespace modelcap
