// The evaluation's parts that need no footage: results.csv, the held-out
// split, the paired bootstrap and the invariant checks (tools/eval/).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "framescope/evaluation/invariants.h"
#include "framescope/evaluation/paired_bootstrap.h"
#include "framescope/evaluation/prepared_scenario.h"
#include "framescope/evaluation/results.h"

namespace {

using framescope::learning::Box;
using namespace framescope::evaluation;

ResultRow Row(const std::string& method, double rate, int phase, std::int64_t streamed,
              std::int64_t selected) {
  ResultRow r;
  r.scenario = "s";
  r.method = method;
  r.rate = rate;
  r.seed = 1;
  r.phase = phase;
  r.phase_name = "p" + std::to_string(phase);
  r.frames_streamed = streamed;
  r.frames_selected = selected;
  r.ap50 = {{"person", 0.5}, {"car", std::nan("")}};
  r.map50 = 0.5;
  r.stream_digest = "d" + std::to_string(phase);
  r.selected_digest = rate == 1.0 ? "all" + std::to_string(phase) : method;
  return r;
}

TEST(ResultsCsv, RoundTripsEveryColumn) {
  ResultRow r = Row("framescope:value/kappa=0.5", 0.05, 3, 480, 24);
  r.phase_name = "dusk, \"late\"";
  r.train_frames = 30;
  r.replay_frames = 6;
  r.pick_run_max = 4;
  r.pick_near_share = 0.25;
  r.heldout_pick_distance = 7.5;
  r.mmd_cv = 0.125;
  r.kappa_min = 1e-4;
  r.kappa_max = 3e-4;
  r.tntk_median = std::nan("");  // a baseline's phase without scores
  r.pick_boxes_mean = 3.5;
  r.pick_empty_share = 0.125;
  r.map50_phase = 0.25;
  r.map50_seen = std::nan("");
  r.bytes_up = 123456789;
  r.bytes_down = 4321;
  r.filter_cloud_bytes_up = 999999999;
  r.filter_cloud_bytes_down = 4321;
  r.train_cloud_bytes_up = 999999999;
  r.train_cloud_bytes_down = 89000;
  r.train_s = 1.25;
  const std::string path = ::testing::TempDir() + "/results.csv";
  ASSERT_TRUE(WriteResults(path, {r}, {"person", "car"}).ok());
  std::vector<std::string> classes;
  auto back = ReadResults(path, classes);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(classes, (std::vector<std::string>{"person", "car"}));
  ASSERT_EQ(back->size(), 1u);
  const ResultRow& b = back->front();
  EXPECT_EQ(b.method, r.method);
  EXPECT_EQ(b.phase_name, r.phase_name);
  EXPECT_EQ(b.rate, 0.05);
  EXPECT_EQ(b.phase, 3);
  EXPECT_EQ(b.frames_selected, 24);
  EXPECT_EQ(b.replay_frames, 6);
  EXPECT_EQ(b.ap50.at("person"), 0.5);
  EXPECT_TRUE(std::isnan(b.ap50.at("car")));
  EXPECT_TRUE(std::isnan(b.map50_seen));
  EXPECT_EQ(b.bytes_up, 123456789);
  EXPECT_EQ(b.train_cloud_bytes_down, 89000);
  EXPECT_EQ(b.train_s, 1.25);
  EXPECT_EQ(b.stream_digest, "d3");
  EXPECT_EQ(b.pick_run_max, 4);
  EXPECT_EQ(b.pick_near_share, 0.25);
  EXPECT_EQ(b.heldout_pick_distance, 7.5);
  EXPECT_EQ(b.mmd_cv, 0.125);
  EXPECT_EQ(b.kappa_min, 1e-4);
  EXPECT_EQ(b.kappa_max, 3e-4);
  EXPECT_TRUE(std::isnan(b.tntk_median));
  EXPECT_EQ(b.pick_boxes_mean, 3.5);
  EXPECT_EQ(b.pick_empty_share, 0.125);
  EXPECT_EQ(CsvLine(b, classes), CsvLine(r, classes));
}

// The same file with CRLF line ends (saved by a spreadsheet) reads the
// same rows; before, the header's last column kept its '\r' and was refused.
TEST(ResultsCsv, ReadsCrlfLineEnds) {
  ResultRow r = Row("framescope:paper", 0.1, 2, 480, 48);
  r.pick_empty_share = 0.25;
  const std::string text = CsvHeader({"person"}) + "\r\n" + CsvLine(r, {"person"}) + "\r\n";
  const std::string path = ::testing::TempDir() + "/crlf.csv";
  {
    std::ofstream out(path, std::ios::binary);
    out << text;
  }
  std::vector<std::string> classes;
  auto back = ReadResults(path, classes);
  ASSERT_TRUE(back.ok()) << back.status().message();
  ASSERT_EQ(back->size(), 1u);
  EXPECT_EQ(back->front().pick_empty_share, 0.25);
  EXPECT_EQ(CsvLine(back->front(), classes), CsvLine(r, {"person"}));
}

// A results.csv from before the picks' label columns (it ends at
// tntk_median) still reads, with them NaN, so older runs merge with newer.
TEST(ResultsCsv, ReadsTheLayoutBeforeThePicksLabelColumns) {
  ResultRow r = Row("random", 0.1, 2, 480, 48);
  r.tntk_median = 21.5;
  r.pick_boxes_mean = 6.0;
  r.pick_empty_share = 0.0;
  const std::string strip = ",pick_boxes_mean,pick_empty_share";
  std::string header = CsvHeader({"person"});
  ASSERT_EQ(header.substr(header.size() - strip.size()), strip);
  header.resize(header.size() - strip.size());
  std::string line = CsvLine(r, {"person"});
  ASSERT_EQ(line.substr(line.size() - 4), ",6,0");
  line.resize(line.size() - 4);
  const std::string path = ::testing::TempDir() + "/older.csv";
  std::ofstream(path) << header << "\n" << line << "\n";
  std::vector<std::string> classes;
  auto back = ReadResults(path, classes);
  ASSERT_TRUE(back.ok()) << back.status().message();
  ASSERT_EQ(back->size(), 1u);
  EXPECT_EQ(classes, std::vector<std::string>{"person"});
  EXPECT_EQ(back->front().tntk_median, 21.5);
  EXPECT_EQ(back->front().frames_selected, 48);
  EXPECT_TRUE(std::isnan(back->front().pick_boxes_mean));
  EXPECT_TRUE(std::isnan(back->front().pick_empty_share));
  // A row of the newer layout under the older header is one too long.
  std::ofstream(path) << header << "\n" << CsvLine(r, {"person"}) << "\n";
  EXPECT_NE(ReadResults(path, classes).status().message().find(":2: "), std::string::npos);
}

TEST(ResultsCsv, ErrorsNameTheLineAndColumn) {
  const std::string path = ::testing::TempDir() + "/bad.csv";
  std::ofstream(path)
      << CsvHeader({"person"}) << "\n"
      << CsvLine(Row("random", 0.1, 1, 10, 1), {"person"}) << "\n"
      << "s,random,0.1,1,1,p1,ten,1,0,0,0.5,0.5,0.5,0.5,1,1,1,1,1,1,0,d,d,1,0.5,3,0.1,1,1,20,1,0\n";
  std::vector<std::string> classes;
  auto bad = ReadResults(path, classes);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find(":3: column 'frames_streamed' = 'ten': not a number"),
            std::string::npos)
      << bad.status().message();
  std::ofstream(path) << "scenario,method\n";
  EXPECT_NE(ReadResults(path, classes).status().message().find(":1: not a framescope-eval"),
            std::string::npos);
  std::ofstream(path) << CsvHeader({"person"}) << "\ns,random\n";
  EXPECT_NE(ReadResults(path, classes).status().message().find(":2: 2 fields, the header has"),
            std::string::npos);
}

TEST(HeldOut, RunsOfChunkFramesEvenlySpread) {
  const auto held = HeldOut(100, 0.2, 10);
  std::size_t n = 0;
  for (std::size_t i = 0; i < held.size(); ++i) {
    n += held[i];
    EXPECT_EQ(held[i], (i >= 20 && i < 30) || (i >= 70 && i < 80)) << i;
  }
  EXPECT_EQ(n, 20u);
  // A last run shorter than a chunk is held out whole or not at all.
  const auto tail = HeldOut(25, 0.5, 10);  // runs 0-9, 10-19, 20-24; runs 1 held
  EXPECT_TRUE(tail[10] && tail[19]);
  EXPECT_FALSE(tail[9] || tail[20]);
}

std::vector<std::vector<Box>> Truth(int frames) {
  std::vector<std::vector<Box>> t(frames);
  for (int i = 0; i < frames; ++i) t[i] = {{0, 1, 10.f * i, 0, 10.f * i + 8, 20}};
  return t;
}

TEST(PairedBootstrap, AnIntervalAroundTheRealDifference) {
  const auto truth = Truth(60);
  auto perfect = truth;
  auto half = truth;
  for (std::size_t i = 0; i < half.size(); i += 2) half[i].clear();  // misses every other
  const auto bi = PairedBootstrap({perfect}, {half}, truth, {0}, 1000, 7);
  EXPECT_NEAR(bi.delta, 0.5, 1e-9);  // AP 1 against AP 0.5
  EXPECT_EQ(bi.resamples, 1000);
  EXPECT_GT(bi.low, 0.3);
  EXPECT_LT(bi.high, 0.7);
  EXPECT_LT(bi.low, bi.delta);
  EXPECT_GT(bi.high, bi.delta);
  // A method against itself: exactly zero, every resample.
  const auto same = PairedBootstrap({half}, {half}, truth, {0}, 200, 7);
  EXPECT_EQ(same.delta, 0);
  EXPECT_EQ(same.low, 0);
  EXPECT_EQ(same.high, 0);
  // Drawn by units of ten frames: the same difference, a wider interval
  // (six observations, not sixty).
  std::vector<int> units(60);
  for (int i = 0; i < 60; ++i) units[i] = i / 10;
  auto uneven = half;  // misses in whole units: frames of units 0-2 only
  for (std::size_t i = 0; i < uneven.size(); ++i)
    uneven[i] = i < 30 ? std::vector<Box>{} : truth[i];
  const auto by_frame = PairedBootstrap({perfect}, {uneven}, truth, {0}, 1000, 7);
  const auto by_unit = PairedBootstrap({perfect}, {uneven}, truth, {0}, 1000, 7, units);
  EXPECT_NEAR(by_unit.delta, by_frame.delta, 1e-12);
  EXPECT_GT(by_unit.high - by_unit.low, 2 * (by_frame.high - by_frame.low));
  // Seeds pair up: the mean difference over seed pairs.
  const auto two = PairedBootstrap({perfect, half}, {half, half}, truth, {0}, 200, 7);
  EXPECT_NEAR(two.delta, 0.25, 1e-9);
}

TEST(Invariants, HoldOnGoodRowsAndNameEachViolation) {
  std::vector<ResultRow> rows;
  for (const char* m : {"random", "framescope:paper"})
    for (double rate : {0.1, 1.0})
      for (int p = 0; p <= 2; ++p)
        rows.push_back(Row(m, rate, p, p ? 100 : 0, p ? static_cast<std::int64_t>(rate * 100) : 0));
  const auto good = CheckInvariants(rows, 300);
  ASSERT_EQ(good.size(), 3u);
  for (const auto& line : good) EXPECT_EQ(line.rfind("ok: ", 0), 0u) << line;

  auto other_frames = rows;
  other_frames[1].stream_digest = "elsewhere";
  EXPECT_NE(CheckInvariants(other_frames, 300)[0].find("VIOLATED: phase 1"), std::string::npos);
  auto too_many = rows;
  too_many[1].frames_selected = 20;  // random at 10% of 100 frames
  bool found = false;
  for (const auto& l : CheckInvariants(too_many, 300))
    found = found || l.find("VIOLATED: random rate 0.1 seed 1 phase 1 selected 0.200") == 0;
  EXPECT_TRUE(found);
  auto full_differs = rows;
  for (auto& r : full_differs)
    if (r.method == "random" && r.rate == 1.0 && r.phase == 2) r.selected_digest = "other";
  found = false;
  for (const auto& l : CheckInvariants(full_differs, 300))
    found = found || l == "VIOLATED: the 100% arm differs between methods at seed 1, phase 2";
  EXPECT_TRUE(found);
}

}  // namespace
