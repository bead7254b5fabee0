#include "framescope/ipc/control_protocol.h"

#include "framescope/base/json_depth.h"

namespace framescope::ipc {
namespace {

using Json = nlohmann::json;
constexpr int kMaxDepth = 8;

std::string Dump(const Json& j) {
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

bool Fail(ControlError& e, const char* code, std::string message) {
  e.code = code;
  e.message = std::move(message);
  return false;
}

}  // namespace

bool ParseControlRequest(std::string_view line, ControlRequest& out, ControlError& error) {
  if (line.size() >= kMaxRequestBytes)
    return Fail(error, "bad_request",
                "request longer than " + std::to_string(kMaxRequestBytes - 1) + " bytes");
  if (!JsonNestingWithin(line, kMaxDepth))
    return Fail(error, "bad_request", "request nested deeper than " + std::to_string(kMaxDepth));
  Json j = Json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object())
    return Fail(error, "bad_request", "a request is one JSON object per line");
  auto v = j.find("v");
  if (v == j.end() || !v->is_number_integer())
    return Fail(error, "bad_request", "\"v\" (the protocol version) must be an integer");
  if (v->get<std::int64_t>() != kControlVersion)
    return Fail(error, "version",
                "protocol version " + Dump(*v) + " is not spoken here (this daemon speaks " +
                    std::to_string(kControlVersion) + ")");
  auto cmd = j.find("cmd");
  if (cmd == j.end() || !cmd->is_string() || cmd->get_ref<const std::string&>().empty())
    return Fail(error, "bad_request", "\"cmd\" must be a non-empty string");
  out.command = cmd->get<std::string>();
  out.args = Json::object();
  if (auto args = j.find("args"); args != j.end()) {
    if (!args->is_object()) return Fail(error, "bad_request", "\"args\" must be an object");
    out.args = *args;
  }
  return true;
}

std::string EncodeControlRequest(const std::string& command, const Json& args) {
  return Dump(Json{{"v", kControlVersion}, {"cmd", command}, {"args", args}}) + "\n";
}

std::string EncodeControlOk(const Json& result) {
  return Dump(Json{{"v", kControlVersion}, {"ok", true}, {"result", result}}) + "\n";
}

std::string EncodeControlError(const ControlError& e) {
  return Dump(Json{{"v", kControlVersion},
                   {"ok", false},
                   {"error", {{"code", e.code}, {"message", e.message}}}}) +
         "\n";
}

Result<Json> ParseControlResponse(std::string_view line) {
  if (!JsonNestingWithin(line, 64)) return InvalidArgument("response nested too deep");
  Json j = Json::parse(line.begin(), line.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return InvalidArgument("the daemon's answer is not JSON");
  auto ok = j.find("ok");
  if (ok == j.end() || !ok->is_boolean())
    return InvalidArgument("the daemon's answer has no \"ok\"");
  if (ok->get<bool>()) {
    auto r = j.find("result");
    return r == j.end() ? Json::object() : *r;
  }
  std::string code = "failed", message = "unknown error";
  if (auto e = j.find("error"); e != j.end() && e->is_object()) {
    if (auto c = e->find("code"); c != e->end() && c->is_string()) code = c->get<std::string>();
    if (auto m = e->find("message"); m != e->end() && m->is_string())
      message = m->get<std::string>();
  }
  Status s = code == "unavailable" ? Unavailable(code + ": " + message)
                                   : InvalidArgument(code + ": " + message);
  return s;
}

}  // namespace framescope::ipc
