// Errors as values. A Status says what failed and where, in words a user can
// act on ("framescope.toml:12: valuation.window = 1: must be an odd integer >= 3").
// Result<T> is a T or a non-ok Status (std::expected is C++23).
//
// Thread-safety: plain values; distinct objects may be used from distinct threads.
#pragma once

#include <cassert>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace framescope {

enum class Code {
  kOk,
  kInvalidArgument,   // bad config value, bad flag, malformed input row
  kNotFound,          // a file or device that does not exist
  kIo,                // a read or write failed
  kCorrupt,           // data that exists but cannot be decoded (a bad frame, a non-model)
  kUnavailable,       // recoverable: try again later (device gone, no signal)
  kTooLarge,          // over a size or count limit (a request body, a batch)
  kPermissionDenied,  // credentials missing or refused (a token, a certificate)
  kEndOfStream,       // a source has no more frames
  kInternal,          // a broken invariant: a bug
};

std::string_view CodeName(Code code);

class [[nodiscard]] Status {
 public:
  Status() = default;  // ok
  Status(Code code, std::string message) : code_(code), message_(std::move(message)) {
    assert(code != Code::kOk);
  }

  static Status Ok() { return Status(); }

  bool ok() const { return code_ == Code::kOk; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }

  // Returns this error with "context: " in front, the way a caller names
  // the object it was working on. An ok status stays ok.
  Status WithContext(std::string_view context) const;

 private:
  Code code_ = Code::kOk;
  std::string message_;
};

inline Status InvalidArgument(std::string m) {
  return {Code::kInvalidArgument, std::move(m)};
}
inline Status NotFound(std::string m) {
  return {Code::kNotFound, std::move(m)};
}
inline Status IoError(std::string m) {
  return {Code::kIo, std::move(m)};
}
inline Status Corrupt(std::string m) {
  return {Code::kCorrupt, std::move(m)};
}
inline Status Unavailable(std::string m) {
  return {Code::kUnavailable, std::move(m)};
}
inline Status TooLarge(std::string m) {
  return {Code::kTooLarge, std::move(m)};
}
inline Status PermissionDenied(std::string m) {
  return {Code::kPermissionDenied, std::move(m)};
}
inline Status EndOfStream(std::string m) {
  return {Code::kEndOfStream, std::move(m)};
}
inline Status Internal(std::string m) {
  return {Code::kInternal, std::move(m)};
}

// "what: strerror(errnum)"
Status ErrnoStatus(std::string_view what, int errnum);

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}        // NOLINT: implicit by design
  Result(Status status) : v_(std::move(status)) {  // NOLINT: implicit by design
    assert(!std::get<Status>(v_).ok());
  }

  bool ok() const { return std::holds_alternative<T>(v_); }
  // REQUIRES: ok()
  T& value() & { return std::get<T>(v_); }
  const T& value() const& { return std::get<T>(v_); }
  T&& value() && { return std::get<T>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  // The error; Status::Ok() when there is a value.
  Status status() const { return ok() ? Status::Ok() : std::get<Status>(v_); }

 private:
  std::variant<T, Status> v_;
};

}  // namespace framescope

// Returns early from the enclosing function with the error of `expr`.
#define FS_RETURN_IF_ERROR(expr)              \
  do {                                        \
    ::framescope::Status fs_status_ = (expr); \
    if (!fs_status_.ok()) return fs_status_;  \
  } while (0)

// Evaluates `expr`, a Result<T>; returns early with its error, else moves
// its value into `lhs` (a declaration such as `auto x` or an lvalue):
//   FS_ASSIGN_OR_RETURN(auto rows, ReadRows(path));  // rows is the value
// One statement's worth of lines; not inside an unbraced if or loop.
#define FS_ASSIGN_OR_RETURN(lhs, expr) \
  FS_ASSIGN_OR_RETURN_IMPL_(FS_CONCAT_(fs_result_, __LINE__), lhs, expr)
#define FS_ASSIGN_OR_RETURN_IMPL_(result, lhs, expr) \
  auto result = (expr);                              \
  if (!result.ok()) return result.status();          \
  lhs = std::move(result).value()
#define FS_CONCAT_(a, b) FS_CONCAT_INNER_(a, b)
#define FS_CONCAT_INNER_(a, b) a##b
