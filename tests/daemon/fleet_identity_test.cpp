// The vehicle's and the camera's names to the oracle (daemon/fleet_identity.h).
#include "fleet_identity.h"

#include <gtest/gtest.h>

#include <fstream>

#include "framescope/base/identity.h"

namespace {

using framescope::daemon::CameraName;
using framescope::daemon::ResolveFleetIdentity;

TEST(FleetIdentity, TheConfiguredNamesAreUsedAsTheyAre) {
  framescope::config::Config c;
  c.fleet.vehicle_id = "car-0042";
  c.camera.name = "front";
  auto id = ResolveFleetIdentity(c);
  ASSERT_TRUE(id.ok()) << id.status().message();
  EXPECT_EQ(id->vehicle_id, "car-0042");
  EXPECT_EQ(id->camera, "front");
  EXPECT_EQ(id->user_agent,
            std::string("framescoped/") + FRAMESCOPE_VERSION + " (vehicle car-0042; camera front)");
}

TEST(FleetIdentity, TheDerivedVehicleIdIsStableAndIsNotTheMachineId) {
  std::ifstream in("/etc/machine-id");
  std::string machine_id;
  in >> machine_id;
  ASSERT_FALSE(machine_id.empty()) << "every Debian system has /etc/machine-id";
  framescope::config::Config c;
  auto a = ResolveFleetIdentity(c), b = ResolveFleetIdentity(c);
  ASSERT_TRUE(a.ok()) << a.status().message();
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(a->vehicle_id, b->vehicle_id);
  ASSERT_EQ(a->vehicle_id.size(), 16u);
  EXPECT_EQ(a->vehicle_id.find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_EQ(machine_id.find(a->vehicle_id), std::string::npos)
      << "the machine id must not leave the box";
  EXPECT_EQ(framescope::IdentityError(a->vehicle_id), "");
}

TEST(FleetIdentity, TheCameraIsNamedAfterItsSource) {
  framescope::config::CameraConfig cam;
  cam.source = "v4l2:/dev/video0";
  EXPECT_EQ(CameraName(cam), "video0");
  cam.source = "v4l2:/dev/v4l/by-id/usb-Logitech_C920-video-index0";
  EXPECT_EQ(CameraName(cam), "usb-Logitech_C920-video-index0");
  cam.source = "file:/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  EXPECT_EQ(CameraName(cam), "vtest");
  cam.source = "images:/var/lib/frames/run 3/";
  EXPECT_EQ(CameraName(cam), "run-3");
  cam.source = "file:/tmp/...";
  EXPECT_EQ(CameraName(cam), "camera");
  cam.name = "rear";
  EXPECT_EQ(CameraName(cam), "rear");
}

}  // namespace
