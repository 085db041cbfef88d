// Test support: child processes with their output read line by line under deadlines.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace modelcap::testing {

inline std::string binPath(const std::string& name) {
  const char* dir = std::getenv("MODELCAP_BIN_DIR");
  return std::string(dir && *dir ? dir : MODELCAP_BIN_DIR) + "/" + name;
}

class Process {
 public:
  // `inChild` runs in the child between fork and exec (e.g. to enter namespaces); when it
  // throws or returns false the child exits with 126.
  Process(std::vector<std::string> argv, std::vector<std::string> env = {},
          std::function<bool()> inChild = {}) {
    int out[2];
    if (pipe2(out, O_CLOEXEC) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], 1);
      dup2(out[1], 2);
      setpgid(0, 0);
      for (auto& e : env) putenv(strdup(e.c_str()));
      if (inChild) {
        bool ok = false;
        try {
          ok = inChild();
        } catch (...) {
        }
        if (!ok) _exit(126);
      }
      std::vector<char*> args;
      for (auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
    close(out[1]);
    fd_ = out[0];
    fcntl(fd_, F_SETFL, O_NONBLOCK);
  }
  ~Process() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitExit(5000);
    }
    if (fd_ >= 0) close(fd_);
  }
  Process(const Process&) = delete;

  pid_t pid() const { return pid_; }

  // Next output line, or nullopt when the deadline passes or the output ends.
  std::optional<std::string> readLine(int timeoutMs) {
    auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeoutMs);
    while (true) {
      auto nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        all_ += line + "\n";
        return line;
      }
      auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                      deadline - std::chrono::steady_clock::now())
                      .count();
      if (left <= 0 || eof_) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      poll(&p, 1, static_cast<int>(left));
      char buf[4096];
      ssize_t n = read(fd_, buf, sizeof buf);
      if (n > 0) buffer_.append(buf, static_cast<size_t>(n));
      else if (n == 0) eof_ = true;
    }
  }
  // Reads lines until one satisfies `match`; returns it.
  std::optional<std::string> waitFor(const std::function<bool(const std::string&)>& match,
                                     int timeoutMs) {
    auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeoutMs);
    while (true) {
      auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                      deadline - std::chrono::steady_clock::now())
                      .count();
      if (left <= 0) return std::nullopt;
      auto line = readLine(static_cast<int>(left));
      if (!line) return std::nullopt;
      if (match(*line)) return line;
    }
  }
  std::optional<std::string> waitForPrefix(const std::string& prefix, int timeoutMs) {
    return waitFor([&](const std::string& l) { return l.rfind(prefix, 0) == 0; }, timeoutMs);
  }
  // Everything read so far (for failure messages).
  const std::string& output() const { return all_; }

  void signal(int sig) { kill(pid_, sig); }
  // Exit code (or 128+signal), or nullopt if still running at the deadline.
  std::optional<int> waitExit(int timeoutMs) {
    if (exited_) return code_;
    auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeoutMs);
    while (true) {
      int status = 0;
      pid_t r = waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        exited_ = true;
        code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return code_;
      }
      if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
      // Drain output so the child never blocks on a full pipe while we wait.
      pollfd p{fd_, POLLIN, 0};
      poll(&p, 1, 5);
      char buf[4096];
      ssize_t n = read(fd_, buf, sizeof buf);
      if (n > 0) buffer_.append(buf, static_cast<size_t>(n));
    }
  }
  // Reads the remaining output after exit.
  std::string rest() {
    while (readLine(200)) {
    }
    return all_ + buffer_;
  }

 private:
  pid_t pid_ = -1;
  int fd_ = -1;
  std::string buffer_, all_;
  bool eof_ = false, exited_ = false;
  int code_ = -1;
};

}  // namespace modelcap::testing
