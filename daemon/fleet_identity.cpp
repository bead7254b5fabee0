#include "fleet_identity.h"

#include <systemd/sd-id128.h>

#include <cstring>

#include "framescope/base/identity.h"
#include "framescope/base/version.h"

namespace framescope::daemon {
namespace {

// FrameScope's application id for sd_id128_get_machine_app_specific (a
// random 128-bit constant, `systemd-id128 new`; never change it: every
// vehicle's derived name would change with it).
constexpr sd_id128_t kAppId =
    SD_ID128_MAKE(5b, 0e, 91, 7c, 2a, 44, 4f, 63, 9d, 1f, 86, c3, 0b, 7a, e2, 58);

}  // namespace

std::string CameraName(const config::CameraConfig& camera) {
  if (!camera.name.empty()) return camera.name;
  std::string s = camera.source;
  if (const auto colon = s.find(':'); colon != std::string::npos) s = s.substr(colon + 1);
  while (!s.empty() && s.back() == '/') s.pop_back();
  if (const auto slash = s.rfind('/'); slash != std::string::npos) s = s.substr(slash + 1);
  if (const auto dot = s.rfind('.'); dot != std::string::npos && dot > 0) s = s.substr(0, dot);
  std::string name = ToIdentity(s);
  return name.empty() ? "camera" : name;
}

Result<FleetIdentity> ResolveFleetIdentity(const config::Config& config) {
  FleetIdentity id;
  id.vehicle_id = config.fleet.vehicle_id;
  if (id.vehicle_id.empty()) {
    sd_id128_t derived;
    const int r = sd_id128_get_machine_app_specific(kAppId, &derived);
    if (r < 0)
      return ErrnoStatus(
          "fleet.vehicle_id is empty and no name can be derived from /etc/machine-id (set "
          "fleet.vehicle_id)",
          -r);
    char hex[SD_ID128_STRING_MAX];
    sd_id128_to_string(derived, hex);
    id.vehicle_id.assign(hex, 16);
  }
  id.camera = CameraName(config.camera);
  id.user_agent = std::string("framescoped/") + Version() + " (vehicle " + id.vehicle_id +
                  "; camera " + id.camera + ")";
  return id;
}

}  // namespace framescope::daemon
