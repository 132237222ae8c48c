// Status and Result<T>: how expected failures travel (STYLE "Bad input"). Modelled on LevelDB's
// include/leveldb/status.h. Any thread; values are immutable once made.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace hri {

class Status {
 public:
  enum class Code {
    kOk = 0,
    kNotFound,
    kInvalidArgument,   // bad input: malformed JSON, unknown type, schema violation
    kCorruption,        // stored bytes that do not decode or do not verify
    kIoError,           // SQLite or the file system failed (full disk, permissions)
    kBusy,              // a bounded queue is full: retry later (back-pressure)
    kPermissionDenied,  // the caller may not do this (a derived type from outside)
    kTooLarge,          // a request over a configured limit
    kUnavailable,       // the component is closed or stopping
    kNotSupported,      // e.g. a database written by a newer binary
    kTimeout,           // nothing arrived in the time allowed (a stalled sensor): try again
  };

  Status() = default;
  static Status Ok() { return {}; }
  static Status NotFound(std::string_view msg, std::string_view field = {}) {
    return {Code::kNotFound, msg, field};
  }
  static Status InvalidArgument(std::string_view msg, std::string_view field = {}) {
    return {Code::kInvalidArgument, msg, field};
  }
  static Status Corruption(std::string_view msg, std::string_view field = {}) {
    return {Code::kCorruption, msg, field};
  }
  static Status IoError(std::string_view msg) { return {Code::kIoError, msg, {}}; }
  static Status Busy(std::string_view msg) { return {Code::kBusy, msg, {}}; }
  static Status PermissionDenied(std::string_view msg, std::string_view field = {}) {
    return {Code::kPermissionDenied, msg, field};
  }
  static Status TooLarge(std::string_view msg) { return {Code::kTooLarge, msg, {}}; }
  static Status Unavailable(std::string_view msg) { return {Code::kUnavailable, msg, {}}; }
  static Status NotSupported(std::string_view msg) { return {Code::kNotSupported, msg, {}}; }
  static Status Timeout(std::string_view msg) { return {Code::kTimeout, msg, {}}; }

  bool ok() const { return code_ == Code::kOk; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }
  // The input field the failure is about, as a JSON pointer ("/payload/words/0/conf"); may be
  // empty.
  const std::string& field() const { return field_; }
  // A short machine-readable name of the code ("invalid_argument"), used on the wire.
  std::string_view code_name() const;
  std::string to_string() const;

  // Returns a copy whose message is prefixed with `context: ` (and field prefixed with `prefix`).
  Status with_context(std::string_view context, std::string_view field_prefix = {}) const;

 private:
  Status(Code code, std::string_view msg, std::string_view field)
      : code_(code), message_(msg), field_(field) {}
  Code code_ = Code::kOk;
  std::string message_;
  std::string field_;
};

// A value or the Status saying why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Status status) : v_(std::move(status)) { assert(!std::get<Status>(v_).ok()); }  // NOLINT

  bool ok() const { return std::holds_alternative<T>(v_); }
  const Status& status() const {
    static const Status kOk;
    return ok() ? kOk : std::get<Status>(v_);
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

}  // namespace hri
