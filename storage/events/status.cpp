#include "storage/events/status.h"

namespace hri {

std::string_view Status::code_name() const {
  switch (code_) {
    case Code::kOk:
      return "ok";
    case Code::kNotFound:
      return "not_found";
    case Code::kInvalidArgument:
      return "invalid_argument";
    case Code::kCorruption:
      return "corruption";
    case Code::kIoError:
      return "io_error";
    case Code::kBusy:
      return "busy";
    case Code::kPermissionDenied:
      return "permission_denied";
    case Code::kTooLarge:
      return "too_large";
    case Code::kUnavailable:
      return "unavailable";
    case Code::kNotSupported:
      return "not_supported";
    case Code::kTimeout:
      return "timeout";
  }
  return "unknown";
}

std::string Status::to_string() const {
  if (ok()) return "OK";
  std::string s(code_name());
  s += ": ";
  s += message_;
  if (!field_.empty()) {
    s += " (at ";
    s += field_;
    s += ")";
  }
  return s;
}

Status Status::with_context(std::string_view context, std::string_view field_prefix) const {
  if (ok()) return *this;
  Status s = *this;
  s.message_ = std::string(context) + ": " + message_;
  if (!field_prefix.empty()) s.field_ = std::string(field_prefix) + field_;
  return s;
}

}  // namespace hri
