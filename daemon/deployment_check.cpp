#include "deployment_check.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "control_server.h"
#include "fleet_identity.h"
#include "framescope/learning/head.h"
#include "framescope/oracle/client.h"
#include "framescope/valuation/backbone.h"
#include "framescope/valuation/reference_loader.h"

namespace framescope::daemon {
namespace {

std::string Parent(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

// "" when `dir` is a directory the running user may write into, else why not.
std::string WritableDir(const std::string& dir) {
  struct stat st;
  if (::stat(dir.c_str(), &st) != 0) return "'" + dir + "': " + std::strerror(errno);
  if (!S_ISDIR(st.st_mode)) return "'" + dir + "' is not a directory";
  if (::faccessat(AT_FDCWD, dir.c_str(), W_OK | X_OK, AT_EACCESS) != 0)
    return "'" + dir + "' is not writable by this user: " + std::strerror(errno);
  return "";
}

// "" when `path` is a file the running user may read.
std::string ReadableFile(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return "'" + path + "': " + std::strerror(errno);
  if (S_ISDIR(st.st_mode)) return "'" + path + "' is a directory";
  if (::faccessat(AT_FDCWD, path.c_str(), R_OK, AT_EACCESS) != 0)
    return "'" + path + "' is not readable by this user: " + std::strerror(errno);
  return "";
}

void CheckStoreDir(const std::string& dir, std::vector<std::string>& out) {
  const std::string key = "store.dir = \"" + dir + "\": ";
  struct stat st;
  if (::stat(dir.c_str(), &st) == 0) {
    if (std::string why = WritableDir(dir); !why.empty()) out.push_back(key + why);
    return;
  }
  // Created at start: the nearest existing ancestor must take it.
  std::string up = dir;
  do {
    up = Parent(up);
  } while (up != "/" && up != "." && ::stat(up.c_str(), &st) != 0);
  if (std::string why = WritableDir(up); !why.empty())
    out.push_back(key + "cannot be created: " + why);
}

}  // namespace

std::vector<std::string> CheckDeployment(const config::Config& c, const std::string& models_dir) {
  std::vector<std::string> out;
  // The models, loaded as the daemon loads them.
  auto backbone = valuation::Backbone::Load(c.valuation.backbone, models_dir);
  if (!backbone.ok()) out.push_back(backbone.status().message());
  if (backbone.ok() && !c.valuation.mmd.profile.empty()) {
    auto profile = valuation::LoadReference(c.valuation.mmd, "", backbone->dim(), {});
    if (!profile.ok()) out.push_back(profile.status().message());
  }
  if (c.learning.enabled && c.valuation.backbone.model != "builtin:thumbnail" &&
      !c.learning.head.empty()) {
    const std::string head =
        valuation::ResolveModelPath(c.learning.head, models_dir) + "/head.json";
    if (auto h = learning::DetectionHead::Load(head); !h.ok())
      out.push_back("learning.head = \"" + c.learning.head + "\": " + h.status().message());
  }
  if (c.learning.enabled && !c.learning.trainer.empty() &&
      ::access(c.learning.trainer.c_str(), X_OK) != 0)
    out.push_back("learning.trainer = \"" + c.learning.trainer +
                  "\": not an executable file: " + std::strerror(errno));

  // The oracle's credentials (only when there is an oracle).
  if (!c.oracle.url.empty()) {
    if (auto token = oracle::LoadToken(c.oracle.token_file); !token.ok())
      out.push_back(token.status().message());
    if (auto who = ResolveFleetIdentity(c); !who.ok()) out.push_back(who.status().message());
    const std::pair<const char*, const std::string*> files[] = {
        {"oracle.ca_file", &c.oracle.ca_file},
        {"oracle.client_cert", &c.oracle.client_cert},
        {"oracle.client_key", &c.oracle.client_key}};
    for (const auto& [key, path] : files)
      if (!path->empty())
        if (std::string why = ReadableFile(*path); !why.empty())
          out.push_back(std::string(key) + " = \"" + *path + "\": " + why);
  }

  // Where it writes.
  CheckStoreDir(c.store.dir, out);
  if (const std::string dir = Parent(c.control.socket); dir != ControlServer::kDefaultDirectory)
    if (std::string why = WritableDir(dir); !why.empty())
      out.push_back("control.socket = \"" + c.control.socket + "\": " + why);
  if (!c.metrics.textfile.empty())
    if (std::string why = WritableDir(Parent(c.metrics.textfile)); !why.empty())
      out.push_back("metrics.textfile = \"" + c.metrics.textfile + "\": " + why);
  return out;
}

}  // namespace framescope::daemon
