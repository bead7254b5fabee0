// The machine's readings for the idle rule (hal/machine_probes.h), on
// sample files and on this machine.
#include "framescope/hal/machine_probes.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../support/temp_dir.h"

namespace {

void Write(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path) << text;
}

TEST(MachineProbes, LoadAverageFile) {
  framescope::testing::TempDir dir;
  Write(dir.path() + "/loadavg", "0.42 0.30 0.20 1/123 4567\n");
  EXPECT_DOUBLE_EQ(*framescope::hal::ReadLoadAverage(dir.path() + "/loadavg"), 0.42);
  EXPECT_FALSE(framescope::hal::ReadLoadAverage(dir.path() + "/missing"));
  // This machine's, from sysinfo(2): the same figure as /proc/loadavg.
  const double mine = *framescope::hal::ReadLoadAverage();
  const double proc = *framescope::hal::ReadLoadAverage("/proc/loadavg");
  EXPECT_GE(mine, 0.0);
  EXPECT_NEAR(mine, proc, 0.5);
}

TEST(MachineProbes, PowerSupplyDirectory) {
  using framescope::hal::ReadMainsPower;
  framescope::testing::TempDir dir;
  const std::string ps = dir.path() + "/power_supply";
  EXPECT_FALSE(ReadMainsPower(ps).has_value());  // no such directory
  std::filesystem::create_directories(ps);
  EXPECT_FALSE(ReadMainsPower(ps).has_value());  // nothing reported
  Write(ps + "/BAT0/type", "Battery\n");
  EXPECT_EQ(ReadMainsPower(ps), false);  // only a battery
  Write(ps + "/AC/type", "Mains\n");
  Write(ps + "/AC/online", "0\n");
  EXPECT_EQ(ReadMainsPower(ps), false);  // unplugged
  Write(ps + "/AC/online", "1\n");
  EXPECT_EQ(ReadMainsPower(ps), true);
}

}  // namespace
