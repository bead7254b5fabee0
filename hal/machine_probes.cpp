#include "framescope/hal/machine_probes.h"

#include <dirent.h>
#include <sys/sysinfo.h>

#include <ctime>
#include <fstream>

namespace framescope::hal {
namespace {

std::string ReadWord(const std::string& path) {
  std::ifstream in(path);
  std::string w;
  in >> w;
  return w;
}

}  // namespace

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

}  // namespace framescope::hal
