// The control socket's protocol (framescoped <-> framescopectl): one JSON
// object per line each way, over a Unix stream socket.
//
//   request   {"v": 1, "cmd": "status", "args": {...}}        args optional
//   response  {"v": 1, "ok": true, "result": {...}}
//             {"v": 1, "ok": false, "error": {"code": "...", "message": "..."}}
//
// Error codes: "bad_request" (not JSON, wrong shape, too long), "version"
// (a protocol version this daemon does not speak), "unknown_command",
// "failed" (the command ran and failed; the message says why),
// "unavailable" (the feature is not in this build or not configured).
// A request line is at most kMaxRequestBytes including its newline; the
// parser takes untrusted bytes and never throws (tests/ipc/control_fuzz.cpp).
// Thread-safety: free functions on values; reentrant.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "framescope/base/status.h"

namespace framescope::ipc {

inline constexpr int kControlVersion = 1;
inline constexpr std::size_t kMaxRequestBytes = 4096;

struct ControlRequest {
  std::string command;
  nlohmann::json args = nlohmann::json::object();
};

// An error of the protocol: the code of the error object, and its message.
struct ControlError {
  std::string code;
  std::string message;
};

// `line` without its newline. On failure the ControlError says what to answer.
bool ParseControlRequest(std::string_view line, ControlRequest& out, ControlError& error);

std::string EncodeControlRequest(const std::string& command,
                                 const nlohmann::json& args = nlohmann::json::object());
// Each ends with a newline.
std::string EncodeControlOk(const nlohmann::json& result);
std::string EncodeControlError(const ControlError& error);

// The client's side: the result of an ok response, or an error that carries
// the daemon's code and message ("<code>: <message>"); kUnavailable for a
// "unavailable" error, kInvalidArgument for the rest.
Result<nlohmann::json> ParseControlResponse(std::string_view line);

}  // namespace framescope::ipc
