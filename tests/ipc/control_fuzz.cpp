// libFuzzer target for the control socket's request parser: arbitrary
// bytes as one request line. Beyond "no crash, no sanitizer report": a
// request that parses re-encodes to one that parses to the same command
// and arguments.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "framescope/ipc/control_protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view line(reinterpret_cast<const char*>(data), size);
  framescope::ipc::ControlRequest req;
  framescope::ipc::ControlError err;
  if (!framescope::ipc::ParseControlRequest(line, req, err)) {
    if (err.code.empty() || err.message.empty()) std::abort();
    return 0;
  }
  std::string again = framescope::ipc::EncodeControlRequest(req.command, req.args);
  again.pop_back();  // the newline
  framescope::ipc::ControlRequest back;
  if (!framescope::ipc::ParseControlRequest(again, back, err)) {
    // Only a re-encoding that grew past the limit (escapes) may fail.
    if (again.size() < framescope::ipc::kMaxRequestBytes) std::abort();
    return 0;
  }
  if (back.command != req.command || back.args != req.args) std::abort();
  (void)framescope::ipc::ParseControlResponse(line);
  return 0;
}
