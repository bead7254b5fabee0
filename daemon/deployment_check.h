// `framescoped --check-config`: beyond the file's syntax and ranges
// (config/), whether this config can start here: the models load, the
// oracle's token, CA and client certificate are readable, and the store,
// control socket and metrics directories are there and writable by the
// user running the check (under the packaged unit, run it as that user:
// `runuser -u framescope -- framescoped --check-config ...`).
//
// It creates nothing: a directory the daemon would create (store.dir and
// its parents) only needs a writable existing ancestor; the control
// socket's directory must exist, except the packaged default's
// /run/framescope, which the unit's RuntimeDirectory= makes.
// Thread-safety: a plain function; loads models, so it takes a second or two.
#pragma once

#include <string>
#include <vector>

#include "framescope/config/config.h"

namespace framescope::daemon {

// The problems found, each naming the key, the path and what is wrong;
// empty when the deployment looks startable.
std::vector<std::string> CheckDeployment(const config::Config& config,
                                         const std::string& models_dir);

}  // namespace framescope::daemon
