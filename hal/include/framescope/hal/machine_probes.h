// Readings of the machine the daemon runs on, for the learning thread's
// idle rule (learning/idle_monitor.h): the load average, whether it is on
// mains power, the local time of day. Each returns nullopt when the machine
// does not say, and the rule decides what that means.
// Thread-safety: reentrant.
#pragma once

#include <chrono>
#include <optional>
#include <string>

namespace framescope::hal {

// The 1-minute load average: from sysinfo(2) when `path` is empty (the
// unit's ProcSubset=pid hides /proc/loadavg), else the first field of the
// file at `path` (a file laid out as /proc/loadavg); nullopt when unreadable.
std::optional<double> ReadLoadAverage(const std::string& path = "");
// Whether the box is on mains power: true when a power supply of type
// "Mains" or "USB" is online, false when such a supply is offline or only
// batteries are reported, nullopt when `dir` (/sys/class/power_supply)
// reports no supply at all (most edge boxes on vehicle DC).
std::optional<bool> ReadMainsPower(const std::string& dir = "/sys/class/power_supply");
// Minutes since local midnight (localtime_r, so TZ applies).
int LocalMinuteOfDay(std::chrono::system_clock::time_point now);

}  // namespace framescope::hal
