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

#include "framescope/base/command_line.h"
#include "framescope/base/human_format.h"
#include "framescope/base/unique_fd.h"
#include "framescope/config/config.h"
#include "framescope/ipc/control_protocol.h"
#include "gallery.h"

namespace {

using framescope::FormatBytes;
using framescope::FormatDuration;
using Json = nlohmann::json;
constexpr int kOk = 0, kFailed = 1, kUsage = 2, kUnreachable = 3, kUnavailable = 4;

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
  std::printf("framescoped (pid %lld), up %s\n", s.value("pid", 0LL),
              FormatDuration(s.value("uptime_s", 0.0)).c_str());
  std::printf("  %s\n", s.value("status", "").c_str());
  const Json& cam = s["camera"];
  const Json& counters = s["counters"];
  // A file source that ended has no rate; "0.0 fps" would read as a stall.
  const bool ended = counters.value("source_ended", false);
  char rate[32];
  std::snprintf(rate, sizeof rate, "%.1f fps", cam.value("fps", 0.0));
  std::printf("camera:    %s, %s\n", cam.value("source", "").c_str(),
              ended ? "ended (the source has no more frames)" : rate);
  const Json& sel = s["selection"];
  const Json& sp = s["spool"];
  const char* full = !sel.value("paused_spool_full", false) ? ""
                     : sp.value("disk_full", false)         ? ", PAUSED: disk full"
                                                            : ", PAUSED: spool full";
  // 0 means "no limit" for both budgets (framescope.toml(5)).
  const long long frames_per_hour = sel.value("frames_per_hour", 0LL);
  const long long bytes_per_hour = sel.value("uplink_bytes_per_hour", 0LL);
  const std::string frames_budget =
      frames_per_hour > 0 ? std::to_string(frames_per_hour) + " frames/h" : "no frame limit";
  const std::string bytes_budget = bytes_per_hour > 0
                                       ? FormatBytes(static_cast<double>(bytes_per_hour)) + "/h"
                                       : "no byte limit";
  std::printf("selection: %s at rate %g, block %lld frames, %s, %s%s%s\n",
              sel.value("policy", "").c_str(), sel.value("rate", 0.0),
              sel.value("block_frames", 0LL), frames_budget.c_str(), bytes_budget.c_str(),
              sel.value("paused_by_operator", false) ? ", PAUSED by the operator" : "", full);
  std::printf("spool:     %s, %s of %s%s\n", sp.value("dir", "").c_str(),
              FormatBytes(sp.value("bytes", 0.0)).c_str(),
              FormatBytes(sp.value("quota_bytes", 0.0)).c_str(),
              sp.value("reserve_bytes", 0LL) > 0 && !sp.value("reserve_held", true)
                  ? ", disk reserve not held"
                  : "");
  const Json& up = s["uplink"];
  const long long pending = sp.value("frames_pending", 0LL);
  std::string waiting = std::to_string(pending) + " frames pending";
  if (pending > 0)
    waiting += ", the oldest " + FormatDuration(sp.value("oldest_pending_age_s", 0.0)) + " old";
  std::printf("uplink:    %s%s%s; %s\n", up.value("state", "").c_str(),
              up.value("url", "").empty() ? "" : ", ", up.value("url", "").c_str(),
              waiting.c_str());
  if (const std::string error = up.value("last_error", ""); !error.empty()) {
    const Json& age = up["last_error_age_s"];
    const Json& next = up["next_attempt_in_s"];
    std::printf(
        "           last error%s: %s%s\n",
        age.is_number() ? (" " + FormatDuration(age.get<double>()) + " ago").c_str() : "",
        error.c_str(),
        next.is_number() ? ("; next try in " + FormatDuration(next.get<double>())).c_str() : "");
  }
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

// The store read directly (StoreView: read-only, beside the daemon); its
// directory from --store, --config, or the running daemon's status.
int Gallery(const std::string& socket, framescope::ctl::GalleryOptions options, bool json) {
  if (options.store_dir.empty()) {
    std::string line;
    if (int rc = Call(socket, "status", Json::object(), line); rc != kOk) {
      std::fprintf(stderr,
                   "framescopectl: gallery: no --store or --config, and the daemon's store.dir "
                   "cannot be asked for\n");
      return rc;
    }
    auto r = framescope::ipc::ParseControlResponse(line);
    if (!r.ok()) {
      std::fprintf(stderr, "framescopectl: %s\n", r.status().message().c_str());
      return kFailed;
    }
    options.store_dir = (*r)["spool"].value("dir", "");
  }
  auto summary = framescope::ctl::WriteGallery(options);
  if (!summary.ok()) {
    std::fprintf(stderr, "framescopectl: %s\n", summary.status().message().c_str());
    return kFailed;
  }
  if (json) {
    std::printf("%s\n", Json{{"index", options.out_dir + "/index.html"},
                             {"frames", summary->frames},
                             {"labelled", summary->labelled},
                             {"unreadable", summary->unreadable}}
                            .dump(2)
                            .c_str());
  } else {
    std::printf("%s/index.html: the newest %zu frames (%zu labelled%s)\n", options.out_dir.c_str(),
                summary->frames, summary->labelled,
                summary->unreadable
                    ? (", " + std::to_string(summary->unreadable) + " unreadable").c_str()
                    : "");
  }
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  std::string socket = "/run/framescope/control.sock", config_path, command;
  bool json = false;
  long long version = 0;
  CLI::App app{
      "framescopectl: operate a running framescoped over its control socket "
      "(framescopectl(1)).\nExit codes: 0 ok, 1 failed, 2 usage, 3 daemon unreachable, "
      "4 not available",
      "framescopectl"};
  // Options are taken before or after the command ("status --json").
  app.fallthrough();
  app.require_subcommand(1);
  app.add_option("--socket", socket, "the daemon's control socket")->capture_default_str();
  app.add_option("--config", config_path, "take the socket from this framescope.toml");
  app.add_flag("--json", json, "print the daemon's answer as JSON");
  auto command_is = [&command](const char* name) { return [&command, name] { command = name; }; };
  app.add_subcommand("status", "state, rates, counters, budgets, spool, uplink, model")
      ->callback(command_is("status"));
  app.add_subcommand("stats", "the counters")->callback(command_is("stats"));
  auto* select = app.add_subcommand("select", "select a frame now");
  select->require_subcommand(1);
  select->add_subcommand("now", "select the next frame, whatever the policy")
      ->callback(command_is("select-now"));
  app.add_subcommand("pause", "stop selecting (frames are still scored)")
      ->callback(command_is("pause"));
  app.add_subcommand("resume", "start selecting again")->callback(command_is("resume"));
  app.add_subcommand("flush", "upload what is pending now")->callback(command_is("flush"));
  app.add_subcommand("reload", "reload the config file (as systemctl reload)")
      ->callback(command_is("reload"));
  auto* profile = app.add_subcommand("profile", "FL-MMD profiles");
  profile->require_subcommand(1);
  profile->add_subcommand("build", "write the frozen FL-MMD reference as a profile file")
      ->callback(command_is("profile-build"));
  app.add_subcommand("retrain", "retrain the detector now, without waiting for an idle window")
      ->callback(command_is("retrain"));
  auto* model = app.add_subcommand("model", "the detector's versions");
  model->require_subcommand(1);
  model->add_subcommand("list", "the detector's versions, their AP@50 and state")
      ->callback(command_is("model-list"));
  auto* rollback = model->add_subcommand("rollback", "make an earlier version active again");
  rollback->add_option("VERSION", version, "the version (framescopectl model list)")
      ->required()
      ->check(framescope::PositiveInteger());
  rollback->callback(command_is("model-rollback"));
  framescope::ctl::GalleryOptions gallery;
  auto* gallery_cmd = app.add_subcommand(
      "gallery", "write a static HTML page of the newest selected frames, their boxes and values");
  gallery_cmd->add_option("--out", gallery.out_dir, "the page's directory (created if missing)")
      ->required();
  gallery_cmd->add_option("--frames", gallery.frames, "how many of the newest frames")
      ->check(CLI::Range(std::size_t{1}, std::size_t{10000}))
      ->capture_default_str();
  gallery_cmd->add_option("--store", gallery.store_dir,
                          "store.dir to read (default: the running daemon's, or --config's)");
  gallery_cmd->callback(command_is("gallery"));
  if (auto exit = framescope::ParseCommandLine(app, argc, argv, kUsage)) return *exit;
  if (!config_path.empty()) {
    auto c = framescope::config::LoadFile(config_path);
    if (!c.ok()) {
      std::fprintf(stderr, "framescopectl: %s\n", c.status().message().c_str());
      return kUsage;
    }
    socket = c->control.socket;
    if (gallery.store_dir.empty()) gallery.store_dir = c->store.dir;
  }
  if (command == "gallery") return Gallery(socket, gallery, json);
  Json args = Json::object();
  if (command == "model-rollback") args["version"] = version;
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
  } else if (command == "select-now") {
    std::printf("the next scored frame will be selected (%lld selected so far)\n",
                r->value("selected_so_far", 0LL));
  } else if (command == "pause" || command == "resume") {
    std::printf("selection %s\n", r->value("paused", false)
                                      ? "paused (frames are still scored; resume to select)"
                                      : "resumed");
  } else if (command == "flush") {
    std::printf("uploading now: %lld frames pending\n", r->value("pending", 0LL));
  } else if (command == "reload") {
    std::printf("%s\n", r->value("outcome", "").c_str());
  } else if (command == "retrain") {
    const Json& v = (*r)["active_version"];
    std::printf("retrain requested; the learner is %s (active model %s)\n",
                r->value("state", "").c_str(), v.is_null() ? "none" : ("v" + v.dump()).c_str());
  } else {
    for (const auto& [k, v] : r->items()) std::printf("%s: %s\n", k.c_str(), v.dump().c_str());
  }
  return kOk;
}
