// Who this daemon is to the oracle (docs/oracle-protocol.md, "Who is
// calling"): the vehicle's and the camera's names, from fleet.vehicle_id
// and camera.name or derived when those are empty.
// Thread-safety: reentrant free functions.
#pragma once

#include <string>

#include "framescope/base/status.h"
#include "framescope/config/config.h"

namespace framescope::daemon {

struct FleetIdentity {
  std::string vehicle_id;
  std::string camera;
  std::string user_agent;  // "framescoped/VERSION (vehicle ID; camera NAME)"
};

// fleet.vehicle_id, or 16 hex digits of systemd's application-specific hash
// of /etc/machine-id (sd_id128_get_machine_app_specific: stable for this
// machine and this application, and the machine id cannot be recovered
// from it). Fails, naming the key to set, when the machine has no id.
Result<FleetIdentity> ResolveFleetIdentity(const config::Config& config);

// camera.name, else from camera.source: the device or file name without
// directory and extension ("video0", "vtest"), made an identity.
std::string CameraName(const config::CameraConfig& camera);

}  // namespace framescope::daemon
