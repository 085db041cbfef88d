// Helpers shared by the launch tests: temporary folders and a thread-safe capture stream.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <ostream>
#include <streambuf>
#include <string>
#include <vector>

namespace modelcap::testing {

// A fresh folder under the test temp dir, removed at destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  // Writes `text` to path()/name and returns the full path.
  std::string write(const std::string& name, const std::string& text) const;

 private:
  std::string path_;
};

// An ostream other threads can read while it is being written, with waits on conditions.
class CaptureStream : public std::ostream {
 public:
  CaptureStream() : std::ostream(&buf_) {}
  std::string text() const { return buf_.text(); }
  // Waits until pred(text) holds or the timeout ends; returns whether it holds.
  bool waitFor(const std::function<bool(const std::string&)>& pred,
               std::chrono::milliseconds timeout = std::chrono::seconds(20)) {
    return buf_.waitFor(pred, timeout);
  }
  bool waitForLine(const std::string& line,
                   std::chrono::milliseconds timeout = std::chrono::seconds(20));

 private:
  class Buf : public std::streambuf {
   public:
    std::string text() const {
      std::lock_guard<std::mutex> lk(m_);
      return s_;
    }
    bool waitFor(const std::function<bool(const std::string&)>& pred,
                 std::chrono::milliseconds timeout) {
      std::unique_lock<std::mutex> lk(m_);
      return cv_.wait_for(lk, timeout, [&] { return pred(s_); });
    }

   protected:
    int overflow(int c) override {
      if (c != traits_type::eof()) {
        std::lock_guard<std::mutex> lk(m_);
        s_.push_back(static_cast<char>(c));
        cv_.notify_all();
      }
      return c;
    }
    std::streamsize xsputn(const char* p, std::streamsize n) override {
      std::lock_guard<std::mutex> lk(m_);
      s_.append(p, static_cast<size_t>(n));
      cv_.notify_all();
      return n;
    }

   private:
    mutable std::mutex m_;
    std::condition_variable cv_;
    std::string s_;
  };
  Buf buf_;
};

std::vector<std::string> lines(const std::string& text);
// The lines that do not come from the supervisor itself ("[launch] ...").
std::vector<std::string> nodeLines(const std::string& text);
// build/bin, where launch_test_child lives.
std::string binDir();

}  // namespace modelcap::testing
