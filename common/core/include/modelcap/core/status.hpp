// Status and Result: the one way expected runtime failures are reported.
// Broken invariants abort (MC_CHECK); exceptions are only for start-up and configuration.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace modelcap {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  // the input is wrong: a flag, a file, a message
  kNotFound,         // a file, topic, node, type that does not exist
  kUnavailable,      // a peer (the master, a device) cannot be reached right now
  kTimeout,          // a bounded wait ran out
  kDataLoss,         // corrupt or truncated data
  kFailedPrecondition,
  kInternal,
};

const char* toString(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status ok() { return {}; }
  bool isOk() const { return code_ == StatusCode::kOk; }
  explicit operator bool() const { return isOk(); }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  std::string toString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status invalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
inline Status notFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status unavailable(std::string m) { return {StatusCode::kUnavailable, std::move(m)}; }
inline Status timeoutError(std::string m) { return {StatusCode::kTimeout, std::move(m)}; }
inline Status dataLoss(std::string m) { return {StatusCode::kDataLoss, std::move(m)}; }
inline Status failedPrecondition(std::string m) {
  return {StatusCode::kFailedPrecondition, std::move(m)};
}
inline Status internalError(std::string m) { return {StatusCode::kInternal, std::move(m)}; }

// A value or the Status that explains why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Status status) : v_(std::move(status)) {  // NOLINT
    if (std::get<Status>(v_).isOk()) {
      std::fprintf(stderr, "modelcap: Result constructed from an OK status\n");
      std::abort();
    }
  }
  bool isOk() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return isOk(); }
  const Status& status() const {
    static const Status kOk;
    return isOk() ? kOk : std::get<Status>(v_);
  }
  T& value() & { return std::get<T>(v_); }
  const T& value() const& { return std::get<T>(v_); }
  T&& value() && { return std::get<T>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status> v_;
};

[[noreturn]] void checkFailed(const char* file, int line, const char* expr, const std::string& msg);

}  // namespace modelcap

// Aborts with a message when an invariant is broken (a bug, not a bad input).
#define MC_CHECK(cond, msg)                                        \
  do {                                                             \
    if (!(cond)) ::modelcap::checkFailed(__FILE__, __LINE__, #cond, (msg)); \
  } while (0)

// Returns the status from the enclosing function when it is not OK.
#define MC_RETURN_IF_ERROR(expr)             \
  do {                                       \
    ::modelcap::Status mc_status_ = (expr);  \
    if (!mc_status_.isOk()) return mc_status_; \
  } while (0)
