// The idle-window rule (learning/idle_monitor.h) on sample readings.
#include "framescope/learning/idle_monitor.h"

#include <gtest/gtest.h>

namespace {

using namespace std::chrono_literals;
using framescope::learning::IdleMonitor;
using framescope::learning::IdleSample;
using Clock = std::chrono::steady_clock;

framescope::config::IdleConfig Config() {
  framescope::config::IdleConfig c;
  c.no_frames_s = 60;
  c.on_source_end = true;
  c.max_load = 1.5;
  c.min_duration_s = 30;
  return c;
}

IdleSample Parked(Clock::time_point now) {
  IdleSample s;
  s.now = now;
  s.since_last_frame = 120s;
  s.load1 = 0.2;
  s.local_minute = 12 * 60;
  return s;
}

TEST(IdleMonitor, IdleOnlyAfterEveryConditionHeldForMinDuration) {
  IdleMonitor m(Config());
  const auto t0 = Clock::now();
  EXPECT_FALSE(m.Update(Parked(t0)));
  EXPECT_EQ(m.reason(), "idle for 0 s of 30 s");
  EXPECT_FALSE(m.Update(Parked(t0 + 29s)));
  EXPECT_TRUE(m.Update(Parked(t0 + 30s)));
  EXPECT_EQ(m.reason(), "idle");
}

TEST(IdleMonitor, ABreakRestartsTheCount) {
  IdleMonitor m(Config());
  const auto t0 = Clock::now();
  m.Update(Parked(t0));
  IdleSample busy = Parked(t0 + 20s);
  busy.load1 = 2.3;
  EXPECT_FALSE(m.Update(busy));
  EXPECT_EQ(m.reason(), "load 2.30 >= 1.50");
  EXPECT_FALSE(m.Update(Parked(t0 + 40s)));  // counts again from 40 s
  EXPECT_TRUE(m.Update(Parked(t0 + 70s)));
}

TEST(IdleMonitor, FramesArrivingUnlessTheFileSourceEnded) {
  IdleMonitor m(Config());
  IdleSample s = Parked(Clock::now());
  s.since_last_frame = 5s;
  EXPECT_FALSE(m.Update(s));
  EXPECT_EQ(m.reason(), "frames arriving");
  s.source_ended = true;
  m.Update(s);
  EXPECT_EQ(m.reason(), "idle for 0 s of 30 s");

  auto c = Config();
  c.on_source_end = false;
  IdleMonitor strict(c);
  strict.Update(s);
  EXPECT_EQ(strict.reason(), "frames arriving");
}

TEST(IdleMonitor, WaitsForLabelsInFlight) {
  auto c = Config();
  c.min_duration_s = 0;
  IdleMonitor m(c);
  IdleSample s = Parked(Clock::now());
  s.labels_in_flight = 12;
  EXPECT_FALSE(m.Update(s));
  EXPECT_EQ(m.reason(), "12 frames still being labelled");
  s.labels_in_flight = 0;
  EXPECT_TRUE(m.Update(s));
}

TEST(IdleMonitor, UnreadableLoadIsBusy) {
  IdleMonitor m(Config());
  IdleSample s = Parked(Clock::now());
  s.load1.reset();
  EXPECT_FALSE(m.Update(s));
  EXPECT_EQ(m.reason(), "load average unreadable");
}

TEST(IdleMonitor, MainsPowerOnlyWhenRequired) {
  IdleSample s = Parked(Clock::now());
  s.on_mains = false;
  auto c = Config();
  c.min_duration_s = 0;
  EXPECT_TRUE(IdleMonitor(c).Update(s));
  c.require_mains = true;
  IdleMonitor m(c);
  EXPECT_FALSE(m.Update(s));
  EXPECT_EQ(m.reason(), "on battery");
  s.on_mains.reset();  // nothing reported: vehicle DC counts as mains
  EXPECT_TRUE(m.Update(s));
}

TEST(IdleMonitor, TimeWindowWrapsMidnight) {
  auto c = Config();
  c.min_duration_s = 0;
  c.window = "22:00-06:00";
  IdleMonitor m(c);
  IdleSample s = Parked(Clock::now());
  s.local_minute = 12 * 60;
  EXPECT_FALSE(m.Update(s));
  EXPECT_EQ(m.reason(), "outside 22:00-06:00");
  s.local_minute = 23 * 60 + 59;
  EXPECT_TRUE(m.Update(s));
  s.local_minute = 5 * 60 + 59;
  EXPECT_TRUE(m.Update(s));
  s.local_minute = 6 * 60;
  EXPECT_FALSE(m.Update(s));
}

TEST(TimeWindow, ParsesAndRejects) {
  int from = 0, to = 0;
  ASSERT_TRUE(framescope::config::ParseTimeWindow("08:30-17:05", from, to));
  EXPECT_EQ(from, 8 * 60 + 30);
  EXPECT_EQ(to, 17 * 60 + 5);
  for (const char* bad : {"", "8:30-17:05", "08:30-24:00", "08:60-09:00", "08:30-08:30",
                          "08:30 17:05", "08:30-17:05x", "ab:cd-ef:gh"})
    EXPECT_FALSE(framescope::config::ParseTimeWindow(bad, from, to)) << bad;
  EXPECT_TRUE(framescope::config::InTimeWindow(8 * 60 + 30, 8 * 60 + 30, 17 * 60));
  EXPECT_FALSE(framescope::config::InTimeWindow(17 * 60, 8 * 60 + 30, 17 * 60));
}
}  // namespace
