#include "metrics.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>

#include "framescope/base/unique_fd.h"

namespace framescope::daemon {
namespace {

bool IsGauge(const std::string& name) {
  return name == "spool_bytes" || name == "frames_pending" || name == "detector_model_version" ||
         name == "frames_retained" || name == "retained_bytes" || name == "oldest_pending_age_s" ||
         name.ends_with("_mean") || name.ends_with("_max");
}

void Append(std::string& out, const std::string& name, const nlohmann::json& v) {
  if (v.is_boolean()) {  // a state ("camera_available"): a 0/1 gauge
    out += "# TYPE framescope_" + name + " gauge\nframescope_" + name +
           (v.get<bool>() ? " 1\n" : " 0\n");
    return;
  }
  if (!v.is_number()) return;
  const bool gauge = IsGauge(name);
  const std::string metric = "framescope_" + name + (gauge ? "" : "_total");
  out += "# TYPE " + metric + (gauge ? " gauge\n" : " counter\n");
  out += metric + " " + v.dump() + "\n";
}

}  // namespace

std::string PrometheusText(const nlohmann::json& stats) {
  std::string out;
  for (const auto& [k, v] : stats.items())
    if (!v.is_object()) Append(out, k, v);
  if (auto u = stats.find("uplink"); u != stats.end() && u->is_object())
    for (const auto& [k, v] : u->items()) Append(out, k, v);
  return out;
}

Status WriteTextfile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (!fd.valid())
    return ErrnoStatus("metrics.textfile = \"" + path + "\": cannot write '" + tmp + "'", errno);
  std::size_t done = 0;
  while (done < text.size()) {
    ssize_t n = ::write(fd.get(), text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return ErrnoStatus("metrics.textfile = \"" + path + "\": write", errno);
    done += static_cast<std::size_t>(n);
  }
  fd.Reset();
  if (::rename(tmp.c_str(), path.c_str()) != 0)
    return ErrnoStatus("metrics.textfile = \"" + path + "\": rename", errno);
  return Status::Ok();
}

}  // namespace framescope::daemon
