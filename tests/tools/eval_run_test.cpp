// framescope-eval run and merge end to end (docs/evaluation.md): a short
// scenario on real footage, with the real detector labelling over TLS on
// loopback (the harness's own framescope-oracle), every method at two
// rates and two seeds, and the harness's own invariants checked from its
// results.csv: every method sees the same frames and selects at the stated
// rate, and one 100% arm a seed serves them all. The scenario is
// written here, with phases and steps the shipped ones do not use (an
// image folder, jpeg, tint, flip:v, crop), as a user would write one.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <set>
#include <sstream>
#include <string>

#include "../evaluation/bdd100k_fixture.h"
#include "../support/process.h"
#include "framescope/evaluation/arm.h"
#include "framescope/evaluation/evaluation_files.h"
#include "framescope/evaluation/results.h"
#include "framescope/oracle/detector.h"

namespace {

using framescope::evaluation::ArmSpec;
using framescope::evaluation::ReadResults;
using framescope::evaluation::ResultRow;

const std::string kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

using framescope::testing::Ran;
using framescope::testing::Slurp;

Ran Eval(const std::string& args) {
  return framescope::testing::RunShell(std::string("FRAMESCOPE_MODELS_DIR=") +
                                           FRAMESCOPE_MODELS_DIR + " " + FRAMESCOPE_EVAL + " " +
                                           args,
                                       ::testing::TempDir());
}

std::string Dir(const std::string& name) {
  return ::testing::TempDir() + "/eval-run/" + name;
}

// The BDD100K test's own folder: the other suite empties eval-run/ when it
// starts, and ctest runs the two at once.
std::string BddDir(const std::string& name) {
  return ::testing::TempDir() + "/eval-run-bdd/" + name;
}

// The third phase's footage: vtest frames 300-379 as a folder of PNGs.
std::string WriteImageFolder() {
  const std::string dir = Dir("street-pngs");
  std::filesystem::create_directories(dir);
  cv::VideoCapture cap(kVtest);
  cv::Mat frame;
  for (int i = 0; i < 380 && cap.read(frame); ++i) {
    if (i < 300) continue;
    char name[32];
    std::snprintf(name, sizeof name, "/f%04d.png", i);
    cv::imwrite(dir + name, frame);
  }
  return dir;
}

constexpr int kStreamed = 60;  // 80 frames a phase, a quarter held out

std::string WriteScenario(const std::string& images) {
  // A daemon config of its own (relative to the scenario file): short
  // retrains keep the test quick under the sanitizers.
  std::ofstream(Dir("short-retrains.toml")) << "[learning]\nsteps = 20\nbatch = 8\n";
  const std::string path = Dir("someone-elses.toml");
  std::ofstream(path) << R"([scenario]
name = "someone-elses"
config = "short-retrains.toml"
seeds = [1, 2]
rates = [0.25, 1.0]
methods = ["random", "periodic", "event", "density",
           "framescope:paper", "framescope:value", "framescope:tntk-only", "framescope:mmd-only"]

[source_domain]
source = "file:)" << kVtest
                      << R"("
frames = [600, 720]
every = 2
steps = 60

[validation]
share = 0.25
chunk_frames = 10

[[phase]]
name = "overcast"
source = "file:)" << kVtest
                      << R"("
frames = [0, 80]
transform = "tint:0.9/1/1.1,jpeg:35"

[[phase]]
name = "upside down at dusk"
source = "file:)" << kVtest
                      << R"("
frames = [100, 180]
transform = "flip:v,gain:0.5,gamma:1.5,noise:8"

[[phase]]
name = "street corner"
source = "images:)" << images
                      << R"("
transform = "crop:0.1/0.2/0.8/0.8"
)";
  return path;
}

class EvalRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::filesystem::remove_all(Dir(""));
    std::filesystem::create_directories(Dir(""));
    scenario_ = new std::string(WriteScenario(WriteImageFolder()));
    first_ = new Ran(Eval("run --scenario " + *scenario_ + " --out " + Dir("full") + " --cache " +
                          Dir("cache") + " --jobs 2"));
  }
  static void TearDownTestSuite() {
    delete scenario_;
    delete first_;
  }
  static std::vector<ResultRow> Rows(const std::string& dir) {
    std::vector<std::string> classes;
    auto rows = ReadResults(dir + "/results.csv", classes);
    EXPECT_TRUE(rows.ok()) << rows.status().message();
    return rows.ok() ? *rows : std::vector<ResultRow>{};
  }
  static std::string* scenario_;
  static Ran* first_;
};
std::string* EvalRun::scenario_ = nullptr;
Ran* EvalRun::first_ = nullptr;

TEST_F(EvalRun, EveryArmRunsAndTheInvariantsHold) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  EXPECT_NE(first_->err.find("oracle: framescope-oracle on https://127.0.0.1:"), std::string::npos)
      << first_->err;
  // 8 methods at 25%, the first method alone at 100%, two seeds.
  EXPECT_NE(first_->err.find("arm 18/18"), std::string::npos) << "progress per arm";
  EXPECT_NE(first_->err.find("left"), std::string::npos) << "time left";
  const auto rows = Rows(Dir("full"));
  ASSERT_EQ(rows.size(), (8u + 1) * 2 * 4) << "(methods + the 100% arm) x seeds x (phases + 1)";

  std::map<int, std::set<std::string>> streams;           // phase -> digests
  std::map<std::string, std::set<std::string>> full_arm;  // seed/phase -> what the 100% arm got
  for (const auto& r : rows) {
    if (r.phase == 0) {
      EXPECT_EQ(r.frames_selected, 0);
      EXPECT_GT(r.map50, 0.2) << "the first head detects: " << r.method;
      continue;
    }
    streams[r.phase].insert(r.stream_digest + "/" + std::to_string(r.frames_streamed));
    EXPECT_EQ(r.frames_streamed, kStreamed) << r.method << " phase " << r.phase;
    // Every method at exactly its rate: one block of 60 frames selects
    // ceil(0.25 * 60) = 15, periodic every 4th of 60 = 15.
    EXPECT_EQ(r.frames_selected, r.rate == 1.0 ? kStreamed : 15)
        << r.method << " rate " << r.rate << " phase " << r.phase;
    EXPECT_GE(r.map50, 0);
    EXPECT_LE(r.map50, 1);
    EXPECT_GT(r.train_frames, 0);
    if (r.phase > 1) {
      EXPECT_GT(r.replay_frames, 0) << "replay from earlier phases";
    }
    // Bytes are measured: every frame up for the cloud baselines, the
    // selected ones for on-vehicle selection.
    EXPECT_GT(r.bytes_up, 0);
    EXPECT_GT(r.filter_cloud_bytes_up, r.bytes_up / 2);
    if (r.rate == 1.0) {
      EXPECT_EQ(r.bytes_up, r.filter_cloud_bytes_up);
    }
    if (r.rate < 1.0) {
      EXPECT_LT(r.bytes_up, r.filter_cloud_bytes_up / 2);
      EXPECT_GT(r.bytes_up, r.filter_cloud_bytes_up / 8);
    }
    EXPECT_EQ(r.train_cloud_bytes_up, r.filter_cloud_bytes_up);
    EXPECT_GT(r.train_cloud_bytes_down, 10000) << "a head file is tens of KiB";
    if (r.rate == 1.0)
      full_arm[std::to_string(r.seed) + "/" + std::to_string(r.phase)].insert(r.method);
  }
  for (const auto& [phase, digests] : streams)
    EXPECT_EQ(digests.size(), 1u) << "every method saw the same frames in phase " << phase;
  ASSERT_EQ(full_arm.size(), 2u * 3);
  for (const auto& [key, got] : full_arm)
    EXPECT_EQ(got, std::set<std::string>{"random"}) << "one 100% arm, the first method's: " << key;
  // The selections below 100% differ between methods (else the check above
  // would prove nothing).
  std::set<std::string> low;
  for (const auto& r : rows)
    if (r.rate < 1.0 && r.phase == 1 && r.seed == 1) low.insert(r.selected_digest);
  EXPECT_GE(low.size(), 4u);

  const std::string report = Slurp(Dir("full") + "/report.md");
  for (const char* line :
       {"- ok: every arm streamed the same frames in every phase",
        "- ok: every arm selected each phase at its stated rate",
        "- ok: at 100% every method that ran it selected the same frames",
        "| 25% | framescope:paper |", "| 25% | framescope:mmd-only |",
        "## Paired bootstrap: FrameScope variant minus the default",
        "| 25% | framescope:value | framescope:paper |", "Ground truth: the oracle's labels",
        "## Bytes on the wire per phase", "| boxes a pick | picks with no box, most in a phase |"})
    EXPECT_NE(report.find(line), std::string::npos) << line << "\n" << report;
  EXPECT_EQ(report.find("VIOLATED"), std::string::npos) << report;
  // Headroom: the 100% arm minus the best other method at 25%, the same
  // difference as the rows' AP@50 after the last phase, mean over seeds.
  const std::size_t headroom = report.find("## Headroom: every frame minus the best other method");
  ASSERT_NE(headroom, std::string::npos) << report;
  const std::size_t row = report.find("\n| 25% | ", headroom);
  ASSERT_NE(row, std::string::npos) << report.substr(headroom);
  std::istringstream cells(report.substr(row + 9, report.find('\n', row + 1) - row - 9));
  std::string best, bar, delta_text;
  cells >> best >> bar >> delta_text;
  std::map<std::string, std::pair<double, int>> last;  // method@rate -> sum, count
  for (const auto& r : rows)
    if (r.phase == 3) {
      auto& [sum, n] = last[r.method + "@" + std::to_string(r.rate)];
      sum += r.map50;
      ++n;
    }
  auto mean = [&](const std::string& key) {
    const auto it = last.find(key);
    return it == last.end() ? std::nan("") : it->second.first / it->second.second;
  };
  const double expected =
      mean("random@" + std::to_string(1.0)) - mean(best + "@" + std::to_string(0.25));
  EXPECT_NEAR(std::stod(delta_text), expected, 1.5e-3) << best << "\n" << report.substr(headroom);
  for (const char* png : {"ap-per-phase-r0.250.png", "ap-vs-rate.png", "uplink.png"}) {
    struct stat st {};
    ASSERT_EQ(::stat((Dir("full") + "/plots/" + png).c_str(), &st), 0) << png << "\n" << report;
    EXPECT_GT(st.st_size, 5000) << png;
  }
}

TEST_F(EvalRun, ASecondRunReadsEverythingFromTheCache) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const Ran again = Eval("run --scenario " + *scenario_ + " --out " + Dir("again") + " --cache " +
                         Dir("cache") + " --no-report --only framescope:value:0.25:2");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(again.err.find("oracle: framescope-oracle on"), std::string::npos)
      << "no oracle needed: " << again.err;
  // The oracle that labelled is still named, from the cache.
  const auto first = framescope::evaluation::ReadValidation(Dir("full") + "/validation.json");
  const auto second = framescope::evaluation::ReadValidation(Dir("again") + "/validation.json");
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_NE(first->oracle_version, "");
  EXPECT_EQ(second->oracle_version, first->oracle_version);
  const auto rows = Rows(Dir("again"));
  ASSERT_EQ(rows.size(), 4u);
  std::vector<std::string> classes = {"person", "car"};
  for (const auto& r : Rows(Dir("full")))
    if (r.method == "framescope:value" && r.rate == 0.25 && r.seed == 2) {
      auto a = r, b = rows.at(static_cast<std::size_t>(r.phase));
      a.train_s = b.train_s = 0;
      EXPECT_EQ(framescope::evaluation::CsvLine(a, classes),
                framescope::evaluation::CsvLine(b, classes))
          << "the same arm gives the same row";
    }
}

TEST_F(EvalRun, OnlyArmsMergeIntoTheSameRows) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const std::string base =
      "run --scenario " + *scenario_ + " --cache " + Dir("cache") + " --no-report --only ";
  ASSERT_EQ(Eval(base + "random:0.25:1 --out " + Dir("job1")).exit_code, 0);
  ASSERT_EQ(
      Eval(base + "density:0.25:1 --only framescope:paper:0.25:1 --out " + Dir("job2")).exit_code,
      0);
  const Ran merged = Eval("merge --out " + Dir("merged") + " " + Dir("job1") + " " + Dir("job2"));
  ASSERT_EQ(merged.exit_code, 0) << merged.err;
  EXPECT_NE(merged.out.find("merge: 12 rows from 2 runs"), std::string::npos) << merged.out;
  const auto rows = Rows(Dir("merged"));
  std::map<std::string, std::string> full;
  std::vector<std::string> classes = {"person", "car"};
  auto key = [](const ResultRow& r) {
    return r.method + "/" + std::to_string(r.rate) + "/" + std::to_string(r.seed) + "/" +
           std::to_string(r.phase);
  };
  for (auto r : Rows(Dir("full"))) {
    r.train_s = 0;
    full[key(r)] = framescope::evaluation::CsvLine(r, classes);
  }
  for (auto r : rows) {
    r.train_s = 0;
    EXPECT_EQ(framescope::evaluation::CsvLine(r, classes), full[key(r)]);
  }
  EXPECT_NE(Slurp(Dir("merged") + "/report.md").find("| 25% | framescope:paper | "),
            std::string::npos)
      << "the bootstrap against the best other method merged";
  // A run of another scenario does not merge.
  std::filesystem::create_directories(Dir("alien"));
  std::ofstream(Dir("alien") + "/validation.json")
      << R"({"scenario":"x","frames":[{"phase":1,"truth":[]}]})";
  const Ran alien = Eval("merge --out " + Dir("merged2") + " " + Dir("job1") + " " + Dir("alien"));
  EXPECT_EQ(alien.exit_code, 2);
  EXPECT_NE(alien.err.find("differs from the first run's"), std::string::npos) << alien.err;
}

// One phase's picks file: each streamed frame's value and whether the arm
// picked it. The fields after `footage` (which is quoted and may hold
// commas) are numbers, so they are read from the right.
std::vector<std::pair<double, bool>> ReadPicks(const std::string& path) {
  std::vector<std::pair<double, bool>> out;
  std::istringstream in(Slurp(path));
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> right;  // misfit, selected, oracle_boxes, ..., value, frame
    std::size_t end = line.size();
    for (int k = 0; k < 12 && end != std::string::npos; ++k) {
      const std::size_t comma = line.rfind(',', end - 1);
      if (comma == std::string::npos) break;
      right.push_back(line.substr(comma + 1, end - comma - 1));
      end = comma;
    }
    if (right.size() != 12) {
      ADD_FAILURE() << path << ": a line without its fields: " << line;
      return {};
    }
    out.emplace_back(std::stod(right[10]), right[1] == "1");
  }
  return out;
}

// The rows' pick_boxes_mean and pick_empty_share are what the picks files
// say of the picked frames' labels (oracle_boxes, two fields from the end).
TEST_F(EvalRun, DiagnosticsSayWhatThePicksLabelsHold) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  int checked = 0;
  for (const auto& r : Rows(Dir("full"))) {
    if (r.phase == 0 || r.seed != 1 || r.rate != 0.25) continue;
    ArmSpec spec;
    spec.method.name = r.method;
    spec.rate = r.rate;
    spec.seed = r.seed;
    std::istringstream in(Slurp(Dir("full") + "/arms/" + spec.Slug() + "/picks-p" +
                                std::to_string(r.phase) + ".csv"));
    std::string line;
    std::getline(in, line);  // header
    EXPECT_NE(line.find(",oracle_boxes,selected,misfit"), std::string::npos) << line;
    int picks = 0, empty = 0, boxes = 0;
    while (std::getline(in, line)) {
      // ..., oracle_boxes, selected, misfit
      const std::size_t misfit = line.rfind(',');
      const std::size_t last = line.rfind(',', misfit - 1);
      const std::size_t before = line.rfind(',', last - 1);
      // The misfit: a mean of squares, about 1 once the statistics settle.
      EXPECT_GE(std::stod(line.substr(misfit + 1)), 0.0) << line;
      if (line.substr(last + 1, misfit - last - 1) != "1") continue;
      const int n = std::stoi(line.substr(before + 1, last - before - 1));
      ++picks;
      boxes += n;
      empty += n == 0;
    }
    ASSERT_EQ(picks, 15) << spec.Slug() << " phase " << r.phase;
    EXPECT_NEAR(r.pick_boxes_mean, static_cast<double>(boxes) / picks, 1e-5) << spec.Slug();
    EXPECT_NEAR(r.pick_empty_share, static_cast<double>(empty) / picks, 1e-5) << spec.Slug();
    ++checked;
  }
  EXPECT_EQ(checked, 8 * 3) << "every method below 100%, every phase";
}

// reverse=1 (a diagnostic): the same scorer, the same values in the picks
// files, but the arm takes the frames the value likes least.
TEST_F(EvalRun, ReverseTakesTheFramesTheValueLikesLeast) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  std::string text = Slurp(*scenario_);
  const std::size_t from = text.find("methods = [");
  const std::size_t to = text.find(']', from);
  ASSERT_NE(from, std::string::npos);
  text.replace(from, to + 1 - from,
               R"(methods = ["framescope:paper", "framescope:paper/reverse=1"])");
  const std::string reversed_scenario = Dir("reversed.toml");  // beside short-retrains.toml
  std::ofstream(reversed_scenario) << text;
  const Ran run =
      Eval("run --scenario " + reversed_scenario + " --out " + Dir("reversed") + " --cache " +
           Dir("cache") + " --no-report --only framescope:paper/reverse=1:0.25:1");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  for (int phase = 1; phase <= 3; ++phase) {
    const std::string file = "/picks-p" + std::to_string(phase) + ".csv";
    const auto by_value = ReadPicks(Dir("full") + "/arms/framescope-paper_r0.25_s1" + file);
    const auto reverse =
        ReadPicks(Dir("reversed") + "/arms/framescope-paper-reverse-1_r0.25_s1" + file);
    ASSERT_EQ(by_value.size(), static_cast<std::size_t>(kStreamed)) << file;
    ASSERT_EQ(reverse.size(), by_value.size()) << file;
    double picked[2] = {0, 0};
    int count[2] = {0, 0};
    for (std::size_t i = 0; i < by_value.size(); ++i) {
      EXPECT_EQ(reverse[i].first, by_value[i].first) << "the scorer's own value: " << file;
      for (int arm = 0; arm < 2; ++arm) {
        const auto& f = arm == 0 ? by_value[i] : reverse[i];
        if (!f.second) continue;
        picked[arm] += f.first;
        ++count[arm];
      }
    }
    ASSERT_EQ(count[0], 15) << file;
    ASSERT_EQ(count[1], 15) << file;
    EXPECT_LT(picked[1] / count[1], picked[0] / count[0])
        << "the reversed arm's picks are worth less on average: " << file;
  }
}

// --pixel-seed draws the noise again: the noisy phase's frames (and so
// its features) change, the phases without noise stay the same frames, the
// draw is recorded for the report, and a run of another draw does not
// merge with one of the shipped draw.
TEST_F(EvalRun, APixelSeedDrawsTheNoiseAgain) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const Ran drawn =
      Eval("run --scenario " + *scenario_ + " --out " + Dir("draw7") + " --cache " + Dir("cache") +
           " --pixel-seed 7 --only framescope:paper:0.25:1 --only random:0.25:1");
  ASSERT_EQ(drawn.exit_code, 0) << drawn.err;
  const auto v = framescope::evaluation::ReadValidation(Dir("draw7") + "/validation.json");
  const auto v0 = framescope::evaluation::ReadValidation(Dir("full") + "/validation.json");
  ASSERT_TRUE(v.ok() && v0.ok());
  EXPECT_EQ(v->pixel_seed, 7u);
  EXPECT_EQ(v0->pixel_seed, 0u);
  EXPECT_NE(Slurp(Dir("draw7") + "/report.md").find("Noise and rain: draw 7"), std::string::npos);

  std::map<int, std::string> shipped;
  for (const auto& r : Rows(Dir("full")))
    if (r.method == "framescope:paper" && r.rate == 0.25 && r.seed == 1 && r.phase > 0)
      shipped[r.phase] = r.stream_digest;
  const auto rows = Rows(Dir("draw7"));
  int compared = 0;
  for (const auto& r : rows) {
    if (r.phase == 0 || r.method != "framescope:paper") continue;
    ASSERT_TRUE(shipped.count(r.phase)) << r.phase;
    ++compared;
    if (r.phase == 2)  // noise:8
      EXPECT_NE(r.stream_digest, shipped[r.phase]) << "the noisy phase drawn again";
    else
      EXPECT_EQ(r.stream_digest, shipped[r.phase]) << "phase " << r.phase << " has no noise";
  }
  EXPECT_EQ(compared, 3);

  const Ran merged =
      Eval("merge --out " + Dir("merged-draws") + " " + Dir("full") + " " + Dir("draw7"));
  EXPECT_EQ(merged.exit_code, 2);
  EXPECT_NE(merged.err.find("differs from the first run's"), std::string::npos) << merged.err;

  // Pooled instead: the arms both draws ran (seed 1 at 25%), each draw's
  // AP and the pooled one, FrameScope against random with each interval.
  const Ran pooled = Eval("pool --out " + Dir("pooled") + " " + Dir("full") + " " + Dir("draw7"));
  ASSERT_EQ(pooled.exit_code, 0) << pooled.err;
  const std::string md = Slurp(Dir("pooled") + "/pooled.md");
  EXPECT_NE(md.find("draw 0 (" + Dir("full") + ") draw 7 (" + Dir("draw7") + ")"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| 25% | framescope:paper | 1 |"), std::string::npos) << md;
  EXPECT_EQ(md.find("| 25% | periodic |"), std::string::npos) << "draw 7 did not run it\n" << md;
  const std::size_t row = md.find("| 25% | framescope:paper | random | ");
  ASSERT_NE(row, std::string::npos) << md;
  EXPECT_NE(md.find(" of 2 |", row), std::string::npos) << md;
  // A draw given twice is refused, by name.
  const Ran twice = Eval("pool --out " + Dir("pooled") + " " + Dir("full") + " " + Dir("full"));
  EXPECT_EQ(twice.exit_code, 2);
  EXPECT_NE(twice.err.find(Dir("full") + " is noise and rain draw 0 again"), std::string::npos)
      << twice.err;
}

// --labels clean trains on the oracle's labels of each frame before its
// phase's condition: the valuation sees the same frames, so the picks files
// list the same frames; their label counts differ where the condition made
// the oracle miss or invent boxes, and not where there is no condition to
// see through (the third phase only crops, and its truth is cropped too).
// Runs of the two kinds do not merge.
TEST_F(EvalRun, CleanLabelsAreTheOraclesOnTheFrameBeforeItsCondition) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const Ran clean = Eval("run --scenario " + *scenario_ + " --out " + Dir("clean") + " --cache " +
                         Dir("cache") + " --labels clean --only framescope:paper:0.25:1");
  ASSERT_EQ(clean.exit_code, 0) << clean.err;
  const auto v = framescope::evaluation::ReadValidation(Dir("clean") + "/validation.json");
  const auto v0 = framescope::evaluation::ReadValidation(Dir("full") + "/validation.json");
  ASSERT_TRUE(v.ok() && v0.ok());
  EXPECT_EQ(v->train_labels, "clean");
  EXPECT_EQ(v0->train_labels, "sent");
  EXPECT_NE(Slurp(Dir("clean") + "/report.md").find("--labels clean"), std::string::npos);

  // Column 12 of a picks file (1-based, after the quoted footage's commas
  // are skipped): oracle_boxes; the rows in stream order.
  auto boxes = [](const std::string& path) {
    std::vector<std::string> counts;
    std::istringstream in(Slurp(path));
    std::string line;
    std::getline(in, line);
    EXPECT_NE(line.find(",oracle_boxes,selected"), std::string::npos) << path << ": " << line;
    while (std::getline(in, line)) {
      const std::size_t close = line.find("\",");  // the footage's closing quote
      std::vector<std::string> cells;
      std::istringstream rest(line.substr(close + 2));
      for (std::string c; std::getline(rest, c, ',');) cells.push_back(c);
      // frame, value, tntk, dynamics, mmd, mmd_in_value, kappa, settled,
      // degenerate, oracle_boxes, selected, misfit
      EXPECT_EQ(cells.size(), 12u) << line;
      counts.push_back(cells.size() == 12 ? cells[0] + "/" + cells[9] : line);
    }
    return counts;
  };
  const std::string arm = "/arms/framescope-paper_r0.25_s1/picks-p";
  int conditioned_differ = 0;
  for (int p = 1; p <= 3; ++p) {
    const auto sent = boxes(Dir("full") + arm + std::to_string(p) + ".csv");
    const auto seen = boxes(Dir("clean") + arm + std::to_string(p) + ".csv");
    ASSERT_EQ(sent.size(), static_cast<std::size_t>(kStreamed)) << "phase " << p;
    ASSERT_EQ(seen.size(), sent.size()) << "phase " << p;
    if (p == 3) {
      EXPECT_EQ(seen, sent) << "a crop is not a condition: the same labels";
      continue;
    }
    for (std::size_t i = 0; i < sent.size(); ++i) conditioned_differ += seen[i] != sent[i];
  }
  EXPECT_GT(conditioned_differ, 0) << "tint, JPEG 35, dusk and noise changed no frame's boxes";

  const Ran merged =
      Eval("merge --out " + Dir("merged-labels") + " " + Dir("full") + " " + Dir("clean"));
  EXPECT_EQ(merged.exit_code, 2);
  EXPECT_NE(merged.err.find("training labels of the frame clean (--labels)"), std::string::npos)
      << merged.err;

  // A run from before --labels (its validation.json has no train_labels)
  // trained on the sent labels, and merges with a run of today's.
  std::filesystem::remove_all(Dir("before-labels"));
  std::filesystem::copy(Dir("full"), Dir("before-labels"),
                        std::filesystem::copy_options::recursive);
  auto old = nlohmann::json::parse(Slurp(Dir("full") + "/validation.json"));
  ASSERT_EQ(old.erase("train_labels"), 1u);
  std::ofstream(Dir("before-labels") + "/validation.json") << old.dump();
  const auto before =
      framescope::evaluation::ReadValidation(Dir("before-labels") + "/validation.json");
  ASSERT_TRUE(before.ok()) << before.status().message();
  EXPECT_EQ(before->train_labels, "sent");
  const Ran sent = Eval("run --scenario " + *scenario_ + " --out " + Dir("sent-today") +
                        " --cache " + Dir("cache") + " --no-report --only random:0.25:2");
  ASSERT_EQ(sent.exit_code, 0) << sent.err;
  const Ran joined = Eval("merge --no-report --out " + Dir("merged-before") + " " +
                          Dir("before-labels") + " " + Dir("sent-today"));
  EXPECT_EQ(joined.exit_code, 0) << joined.err;
}

// The paper's protocol on a dataset in the BDD100K MOT layout: the loader
// orders the records into phases and holds out whole records; validation
// is on the dataset's own boxes. The fixture's frames are vtest's, its
// boxes what the detector finds on them (a stand-in for human labels).
TEST(EvalRunBdd100k, ThePapersProtocolOnTheDatasetsOwnBoxes) {
  std::filesystem::remove_all(BddDir(""));
  const std::string root = BddDir("bdd100k");
  framescope::oracle::DetectorOptions options;
  options.model_path = std::string(FRAMESCOPE_MODELS_DIR) + "/centernet.onnx";
  auto detector = framescope::oracle::Detector::Load(options);
  ASSERT_TRUE(detector.ok()) << detector.status().message();
  std::vector<framescope::testing::FixtureVideo> videos;
  const char* times[] = {"night", "daytime", "dawn/dusk", "daytime",
                         "night", "daytime", "dawn/dusk", "dawn/dusk"};
  for (int i = 0; i < 8; ++i) videos.push_back({"b" + std::to_string(i), "timeofday", times[i]});
  std::size_t truth_boxes = 0;
  framescope::testing::WriteBdd100kFixture(
      root, videos, 8, kVtest, {384, 288}, [&](int, int, const cv::Mat& image) {
        std::vector<framescope::testing::FixtureBox> boxes;
        for (const auto& d : (*detector)->Detect(image))
          if (d.class_id == 0 || d.class_id == 2)
            boxes.push_back({d.class_id == 0 ? "pedestrian" : "car", d.x1, d.y1, d.x2, d.y2});
        truth_boxes += boxes.size();
        return boxes;
      });
  ASSERT_GT(truth_boxes, 64u) << "vtest has people in every frame";
  const std::string path = BddDir("bdd.toml");
  std::ofstream(path) << R"([scenario]
name = "bdd-time"
rates = [0.5]
methods = ["random", "framescope:paper"]
[source_domain]
source = "file:)" << kVtest
                      << R"("
frames = [600, 680]
every = 2
steps = 40
[bdd100k]
root = ")" << root << R"("
domain = "time"
phases = 3
validation_videos = 2
)";
  const Ran r = Eval("run --scenario " + path + " --out " + BddDir("bdd-out") + " --cache " +
                     BddDir("bdd-cache"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string report = Slurp(BddDir("bdd-out") + "/report.md");
  EXPECT_NE(report.find("Ground truth: the dataset's own boxes"), std::string::npos) << report;
  std::vector<std::string> classes;
  auto rows = ReadResults(BddDir("bdd-out") + "/results.csv", classes);
  ASSERT_TRUE(rows.ok()) << rows.status().message();
  ASSERT_EQ(rows->size(), 2u * 4);
  std::vector<std::string> names;
  for (const auto& row : *rows) {
    if (row.method != "random") continue;
    names.push_back(row.phase_name);
    if (row.phase > 0) {
      EXPECT_EQ(row.frames_streamed, 16) << "two records of 8 frames a phase";
    }
    EXPECT_GT(row.map50, 0.2) << "the dataset's boxes are the detector's: the head learns them";
  }
  EXPECT_EQ(names, (std::vector<std::string>{"initial", "daytime", "daytime + dawn/dusk",
                                             "dawn/dusk + night"}));
  const std::string validation = Slurp(BddDir("bdd-out") + "/validation.json");
  EXPECT_NE(validation.find("\"truth_source\":\"dataset\""), std::string::npos);
  EXPECT_NE(validation.find("b5 (daytime)"), std::string::npos) << "a held-out daytime record";
}

TEST(EvalRunErrors, BadInputGetsAClearErrorAndNoRun) {
  const std::string dir = ::testing::TempDir() + "/eval-run-errors";
  std::filesystem::create_directories(dir);
  Ran r = Eval("run --scenario /nonexistent.toml --out " + dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot read scenario file '/nonexistent.toml'"), std::string::npos)
      << r.err;
  std::ofstream(dir + "/bad.toml") << "[scenario]\nname = \"x\"\nmethods = [\"best\"]\n";
  r = Eval("run --scenario " + dir + "/bad.toml --out " + dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("bad.toml:3: scenario.methods[0] = \"best\": method 'best': unknown"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("[[phase]]: at least one phase"), std::string::npos) << r.err;
  std::ofstream(dir + "/ok.toml") << "[scenario]\nname = \"x\"\nmethods = [\"random\"]\n"
                                  << "[source_domain]\nsource = \"file:" << kVtest << "\"\n"
                                  << "[[phase]]\nsource = \"file:" << kVtest << "\"\n";
  r = Eval("run --scenario " + dir + "/ok.toml --out " + dir + " --only random:0.5:1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--only random:0.5:1: rate '0.5' is not one of the scenario's"),
            std::string::npos)
      << r.err;
  r = Eval("run --scenario " + dir + "/ok.toml --out " + dir + " --only event:0.1:1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("the scenario has no method 'event'"), std::string::npos) << r.err;
  r = Eval("run --scenario " + dir + "/ok.toml --out " + dir + " --frobnicate 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("framescope-eval: The following arguments were not expected: --frobnicate"),
            std::string::npos)
      << r.err;
  r = Eval("merge --out " + dir + "/m " + dir + "/nothing-here");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot read '" + dir + "/nothing-here/validation.json'"), std::string::npos)
      << r.err;
}

}  // namespace
