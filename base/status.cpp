#include "framescope/base/status.h"

#include <cerrno>
#include <cstring>

namespace framescope {

std::string_view CodeName(Code code) {
  switch (code) {
    case Code::kOk:
      return "ok";
    case Code::kInvalidArgument:
      return "invalid argument";
    case Code::kNotFound:
      return "not found";
    case Code::kIo:
      return "i/o error";
    case Code::kCorrupt:
      return "corrupt";
    case Code::kUnavailable:
      return "unavailable";
    case Code::kTooLarge:
      return "too large";
    case Code::kPermissionDenied:
      return "permission denied";
    case Code::kEndOfStream:
      return "end of stream";
    case Code::kInternal:
      return "internal error";
  }
  return "unknown";
}

Status Status::WithContext(std::string_view context) const {
  if (ok()) return *this;
  std::string m(context);
  m += ": ";
  m += message_;
  return Status(code_, std::move(m));
}

Status ErrnoStatus(std::string_view what, int errnum) {
  std::string m(what);
  m += ": ";
  m += std::strerror(errnum);
  Code code = Code::kIo;
  if (errnum == ENOENT) code = Code::kNotFound;
  if (errnum == ENODEV || errnum == EAGAIN) code = Code::kUnavailable;
  return Status(code, std::move(m));
}

}  // namespace framescope
