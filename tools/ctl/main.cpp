// framescopectl: operate a running framescoped over its control socket
// (ipc/control_protocol.h). See docs/man/framescopectl.1.
//
// Exit codes (for scripts): 0 done; 1 the daemon refused or the command
// failed; 2 usage error; 3 the daemon cannot be reached (not running, or
// no permission on the socket); 4 not available in this daemon or its config.
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "framescope/base/unique_fd.h"
#include "framescope/config/config.h"
#include "framescope/ipc/control_protocol.h"

namespace {

using Json = nlohmann::json;
constexpr int kOk = 0, kFailed = 1, kUsage = 2, kUnreachable = 3, kUnavailable = 4;

constexpr const char* kUsageText =
    "usage: framescopectl [--socket PATH | --config FILE] [--json] COMMAND\n"
    "commands:\n"
    "  status            state, rates, counters, budgets, spool, uplink, model\n"
    "  stats             the counters\n"
    "  select now        select the next frame, whatever the policy\n"
    "  pause | resume    stop / restart selecting (frames are still scored)\n"
    "  flush             upload what is pending now\n"
    "  reload            reload the config file (as systemctl reload)\n"
    "  profile build     write the frozen FL-MMD reference as a profile file\n"
    "  retrain           retrain the detector now, without waiting for an idle window\n"
    "  model list        the detector's versions, their AP@50 and state\n"
    "  model rollback VERSION   make an earlier version active again\n"
    "exit codes: 0 ok, 1 failed, 2 usage, 3 daemon unreachable, 4 not available\n";

int Usage(const std::string& why) {
  if (!why.empty()) std::fprintf(stderr, "framescopectl: %s\n", why.c_str());
  std::fputs(kUsageText, stderr);
  return kUsage;
}

// One request, one response line; at most 10 s.
int Call(const std::string& path, const std::string& command, const Json& args,
         std::string& response) {
  sockaddr_un addr{};
  if (path.size() >= sizeof addr.sun_path) {
    std::fprintf(stderr, "framescopectl: socket path too long: %s\n", path.c_str());
    return kUsage;
  }
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  framescope::UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (::connect(fd.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    std::fprintf(stderr, "framescopectl: cannot reach framescoped at %s: %s\n", path.c_str(),
                 std::strerror(errno));
    return kUnreachable;
  }
  const std::string request = framescope::ipc::EncodeControlRequest(command, args);
  if (::send(fd.get(), request.data(), request.size(), MSG_NOSIGNAL) !=
      static_cast<ssize_t>(request.size())) {
    std::fprintf(stderr, "framescopectl: %s: %s\n", path.c_str(), std::strerror(errno));
    return kUnreachable;
  }
  char buf[4096];
  while (response.find('\n') == std::string::npos) {
    pollfd p{fd.get(), POLLIN, 0};
    if (::poll(&p, 1, 25000) <= 0) {
      std::fprintf(stderr, "framescopectl: no answer from framescoped within 25 s\n");
      return kUnreachable;
    }
    ssize_t n = ::recv(fd.get(), buf, sizeof buf, 0);
    if (n <= 0) {
      std::fprintf(stderr, "framescopectl: framescoped closed the connection\n");
      return kUnreachable;
    }
    response.append(buf, static_cast<std::size_t>(n));
    if (response.size() > (1u << 24)) return kFailed;
  }
  response.resize(response.find('\n'));
  return kOk;
}

void PrintStatus(const Json& s) {
  std::printf("framescoped (pid %lld), up %.0f s\n", s.value("pid", 0LL), s.value("uptime_s", 0.0));
  std::printf("  %s\n", s.value("status", "").c_str());
  const Json& cam = s["camera"];
  std::printf("camera:    %s, %.1f fps\n", cam.value("source", "").c_str(), cam.value("fps", 0.0));
  const Json& sel = s["selection"];
  const Json& sp = s["spool"];
  const char* full = !sel.value("paused_spool_full", false) ? ""
                     : sp.value("disk_full", false)         ? ", PAUSED: disk full"
                                                            : ", PAUSED: spool full";
  std::printf("selection: %s at rate %g, block %lld frames, %lld frames/h, %lld bytes/h%s%s\n",
              sel.value("policy", "").c_str(), sel.value("rate", 0.0),
              sel.value("block_frames", 0LL), sel.value("frames_per_hour", 0LL),
              sel.value("uplink_bytes_per_hour", 0LL),
              sel.value("paused_by_operator", false) ? ", PAUSED by the operator" : "", full);
  std::printf("spool:     %s, %.1f of %.1f MiB%s\n", sp.value("dir", "").c_str(),
              sp.value("bytes", 0.0) / (1 << 20), sp.value("quota_bytes", 0.0) / (1 << 20),
              sp.value("reserve_bytes", 0LL) > 0 && !sp.value("reserve_held", true)
                  ? ", disk reserve not held"
                  : "");
  const Json& up = s["uplink"];
  std::printf("uplink:    %s%s%s\n", up.value("state", "").c_str(),
              up.value("url", "").empty() ? "" : ", ", up.value("url", "").c_str());
  const Json& m = s["model"];
  if (m.is_null()) {
    std::printf("model:     learning off\n");
  } else {
    const Json& v = m["active_version"];
    std::printf("model:     %s; %s; idle: %s\n", v.is_null() ? "none" : ("v" + v.dump()).c_str(),
                m.value("state", "").c_str(), m.value("idle", "").c_str());
  }
  std::printf("counters:\n");
  for (const auto& [k, v] : s["counters"].items())
    if (!v.is_object()) std::printf("  %-28s %s\n", k.c_str(), v.dump().c_str());
  for (const auto& [k, v] : s["counters"]["uplink"].items())
    std::printf("  %-28s %s\n", k.c_str(), v.dump().c_str());
}

std::string Ap(const Json& v) {
  if (!v.is_number()) return "-";
  char b[16];
  std::snprintf(b, sizeof b, "%.3f", v.get<double>());
  return b;
}

void PrintModels(const Json& r) {
  std::printf("%-8s %-10s %-6s %-7s %-8s %-7s %-8s %s\n", "VERSION", "STATE", "PHASE", "NEW",
              "REPLAYED", "MAP50", "PREVIOUS", "NOTE");
  for (const auto& v : r["versions"])
    std::printf("%-8lld %-10s %-6lld %-7lld %-8lld %-7s %-8s %s\n", v.value("version", 0LL),
                v.value("state", "").c_str(), v.value("phase", 0LL), v.value("train_frames", 0LL),
                v.value("replay_frames", 0LL), Ap(v["map50"]).c_str(),
                Ap(v["parent_map50"]).c_str(), v.value("note", "").c_str());
}

}  // namespace

int main(int argc, char** argv) {
  std::string socket = "/run/framescope/control.sock";
  bool json = false;
  std::vector<std::string> words;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--json") {
      json = true;
    } else if (a == "--socket" && i + 1 < argc) {
      socket = argv[++i];
    } else if (a == "--config" && i + 1 < argc) {
      auto c = framescope::config::LoadFile(argv[++i]);
      if (!c.ok()) return Usage(c.status().message());
      socket = c->control.socket;
    } else if (a == "--help" || a == "-h") {
      std::fputs(kUsageText, stdout);
      return kOk;
    } else if (!a.empty() && a[0] == '-') {
      return Usage("unknown option '" + a + "'");
    } else {
      words.push_back(a);
    }
  }
  if (words.empty()) return Usage("no command");
  std::string command = words[0];
  std::size_t expected = command == "select" || command == "profile" || command == "model" ? 2 : 1;
  if (command == "model" && words.size() > 1 && words[1] == "rollback") expected = 3;
  if (words.size() != expected) return Usage("wrong arguments for '" + command + "'");
  Json args = Json::object();
  if (command == "select") {
    if (words[1] != "now") return Usage("select takes 'now'");
    command = "select-now";
  } else if (command == "profile") {
    if (words[1] != "build") return Usage("profile takes 'build'");
    command = "profile-build";
  } else if (command == "model") {
    if (words[1] != "list" && words[1] != "rollback")
      return Usage("model takes 'list' or 'rollback VERSION'");
    if (words[1] == "rollback") {
      char* end = nullptr;
      const long long v = std::strtoll(words[2].c_str(), &end, 10);
      if (words[2].empty() || *end != '\0' || v <= 0)
        return Usage("model rollback VERSION: '" + words[2] + "' is not a version number");
      args["version"] = v;
    }
    command = "model-" + words[1];
  } else if (command != "status" && command != "stats" && command != "pause" &&
             command != "resume" && command != "flush" && command != "reload" &&
             command != "retrain") {
    return Usage("unknown command '" + command + "'");
  }
  std::string line;
  if (int rc = Call(socket, command, args, line); rc != kOk) return rc;
  auto r = framescope::ipc::ParseControlResponse(line);
  if (!r.ok()) {
    if (json) std::printf("%s\n", line.c_str());
    std::fprintf(stderr, "framescopectl: %s\n", r.status().message().c_str());
    return r.status().code() == framescope::Code::kUnavailable ? kUnavailable : kFailed;
  }
  if (json) {
    std::printf("%s\n", r->dump(2).c_str());
  } else if (command == "status") {
    PrintStatus(*r);
  } else if (command == "stats") {
    for (const auto& [k, v] : r->items())
      if (!v.is_object()) std::printf("%s %s\n", k.c_str(), v.dump().c_str());
    for (const auto& [k, v] : (*r)["uplink"].items())
      std::printf("%s %s\n", k.c_str(), v.dump().c_str());
  } else if (command == "model-list") {
    PrintModels(*r);
  } else {
    for (const auto& [k, v] : r->items()) std::printf("%s: %s\n", k.c_str(), v.dump().c_str());
  }
  return kOk;
}
