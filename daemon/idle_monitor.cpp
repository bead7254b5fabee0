#include "idle_monitor.h"

#include <dirent.h>
#include <sys/sysinfo.h>

#include <cstdio>
#include <ctime>
#include <fstream>

namespace framescope::daemon {
namespace {

std::string ReadWord(const std::string& path) {
  std::ifstream in(path);
  std::string w;
  in >> w;
  return w;
}

std::string Fixed2(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

}  // namespace

IdleMonitor::IdleMonitor(const config::IdleConfig& config) : config_(config) {
  have_window_ =
      !config_.window.empty() && config::ParseTimeWindow(config_.window, window_from_, window_to_);
}

bool IdleMonitor::Update(const IdleSample& s) {
  std::string why;
  const bool parked = s.since_last_frame >= std::chrono::seconds(config_.no_frames_s) ||
                      (config_.on_source_end && s.source_ended);
  if (!parked) {
    why = "frames arriving";
  } else if (!s.load1) {
    why = "load average unreadable";
  } else if (*s.load1 >= config_.max_load) {
    why = "load " + Fixed2(*s.load1) + " >= " + Fixed2(config_.max_load);
  } else if (config_.require_mains && s.on_mains && !*s.on_mains) {
    why = "on battery";
  } else if (have_window_ && !config::InTimeWindow(s.local_minute, window_from_, window_to_)) {
    why = "outside " + config_.window;
  } else if (s.labels_in_flight > 0) {
    why = std::to_string(s.labels_in_flight) + " frames still being labelled";
  }
  if (!why.empty()) {
    since_.reset();
    reason_ = why;
    return false;
  }
  if (!since_) since_ = s.now;
  const auto held = std::chrono::duration_cast<std::chrono::seconds>(s.now - *since_);
  if (held < std::chrono::seconds(config_.min_duration_s)) {
    reason_ = "idle for " + std::to_string(held.count()) + " s of " +
              std::to_string(config_.min_duration_s) + " s";
    return false;
  }
  reason_ = "idle";
  return true;
}

std::optional<double> ReadLoadAverage(const std::string& path) {
  if (path.empty()) {
    struct sysinfo info {};
    if (::sysinfo(&info) != 0) return std::nullopt;
    return static_cast<double>(info.loads[0]) / static_cast<double>(1 << SI_LOAD_SHIFT);
  }
  std::ifstream in(path);
  double load = 0;
  if (!(in >> load)) return std::nullopt;
  return load;
}

std::optional<bool> ReadMainsPower(const std::string& dir) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return std::nullopt;
  bool mains_seen = false, mains_online = false, battery_seen = false;
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name == "." || name == "..") continue;
    const std::string type = ReadWord(dir + "/" + name + "/type");
    if (type == "Mains" || type == "USB") {
      mains_seen = true;
      mains_online |= ReadWord(dir + "/" + name + "/online") == "1";
    } else if (type == "Battery") {
      battery_seen = true;
    }
  }
  ::closedir(d);
  if (mains_seen) return mains_online;
  if (battery_seen) return false;
  return std::nullopt;
}

int LocalMinuteOfDay(std::chrono::system_clock::time_point now) {
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm tm{};
  ::localtime_r(&t, &tm);
  return tm.tm_hour * 60 + tm.tm_min;
}

}  // namespace framescope::daemon
