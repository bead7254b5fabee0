// The learning loop end to end, all real: vtest.avi in three photometric
// conditions (docs/conditions.md: original, dusk, fog) streams through
// framescoped, whose selected frames framescope-oracle labels over TLS on
// loopback; after each phase the file source ends, the idle window opens,
// and the daemon retrains with the real framescope-train, validates and
// promotes or rejects. Run with replay and without it. Then the live swap:
// a rollback reaches the valuation thread while the camera keeps going.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "../support/net.h"
#include "../support/process.h"
#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"
#include "../support/tls.h"
#include "framescope/scenario/transform.h"

namespace {

using namespace std::chrono_literals;
using framescope::testing::Eventually;
using framescope::testing::FreePort;
using framescope::testing::QueryText;
using framescope::testing::Slurp;
using framescope::testing::TempDir;
using framescope::testing::TestPki;
using framescope::testing::Wait;
using framescope::testing::WaitForLog;
using Json = nlohmann::json;
namespace fs = std::filesystem;

const std::string kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
const std::string kModelsEnv = std::string("FRAMESCOPE_MODELS_DIR=") + FRAMESCOPE_MODELS_DIR;
constexpr int kPhaseFrames = 200;
// The project's conditions (docs/conditions.md).
const char* const kConditions[] = {"", "gain:0.45,gamma:1.6,noise:10", "haze:0.6,blur:1.5"};
const char* const kNames[] = {"original", "dusk", "fog"};
// How much AP@50 on the first condition a promoted head may lose against
// the head it replaced (docs/learning.md, "What the loop keeps").
constexpr double kForgettingMargin = 0.10;

// stdout of a command (framescopectl), and its exit code.
std::string RunCommand(const std::string& command, int* rc = nullptr) {
  const framescope::testing::Ran r = framescope::testing::RunShell(command, ::testing::TempDir());
  if (rc) *rc = r.exit_code;
  return r.out;
}

struct PhaseResult {
  int version = 0;
  std::string state;
  int replay_frames = 0;
  Json metrics;
  double Candidate(int phase) const { return At("candidate", phase); }
  double Active(int phase) const { return At("active", phase); }
  // -1 when not measured (no such model, or no ground truth in that phase).
  double At(const char* who, int phase) const {
    const auto m = metrics.find(who);
    if (m == metrics.end()) return -1;
    const auto p = m->find("phase_map50");
    if (p == m->end()) return -1;
    const auto it = p->find(std::to_string(phase));
    return it == p->end() ? -1 : it->get<double>();
  }
};

class LearningE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // The three phases' frames, written once for both arms.
    frames_ = new TempDir("framescope-phases");
    cv::VideoCapture cap(kVtest);
    cv::Mat f;
    char name[32];
    for (int phase = 0; phase < 3; ++phase) {
      const std::string dir = frames_->path() + "/" + kNames[phase];
      fs::create_directories(dir);
      auto t = framescope::scenario::Transform::Parse(kConditions[phase]);
      ASSERT_TRUE(t.ok()) << t.status().message();
      std::mt19937_64 rng(static_cast<std::uint64_t>(phase) + 1);
      for (int i = 0; i < kPhaseFrames && cap.read(f); ++i) {
        ASSERT_TRUE(t->Apply(f, rng).ok());
        std::snprintf(name, sizeof name, "/%04d.jpg", i);
        ASSERT_TRUE(cv::imwrite(dir + name, f));
      }
    }
  }
  static void TearDownTestSuite() { delete frames_; }

  void SetUp() override {
    ASSERT_TRUE(pki_.ok());
    port_ = FreePort();
    oracle_log_ = Path("oracle.log");
    oracle_ = framescope::testing::Spawn(
        FRAMESCOPE_ORACLE,
        {"--listen", "127.0.0.1:" + std::to_string(port_), "--cert", pki_.path("server.pem"),
         "--key", pki_.path("server.key"), "--token-file", pki_.path("token"), "--workers", "1"},
        oracle_log_, {kModelsEnv});
    ASSERT_TRUE(WaitForLog(oracle_log_, "serving model", 60s)) << Slurp(oracle_log_);
  }
  void TearDown() override {
    for (pid_t p : {daemon_, oracle_})
      if (p > 0) {
        ::kill(p, SIGKILL);
        Wait(p);
      }
  }

  std::string Path(const std::string& f) const { return dir_.path() + "/" + f; }

  std::string WriteConfig(const std::string& source, double replay_share,
                          const std::string& at_end = "idle", const std::string& pace = "max") {
    const std::string path = Path("framescope.toml");
    std::ofstream(path) << "[camera]\nsource = \"" << source << "\"\npace = \"" << pace
                        << "\"\nfps = 10\nat_end = \"" << at_end
                        << "\"\n[selection]\nrate = 0.5\nblock_frames = 20\n[store]\ndir = \""
                        << Path(store_) << "\"\n[oracle]\nurl = \"https://127.0.0.1:" << port_
                        << "\"\ntoken_file = \"" << pki_.path("token") << "\"\nca_file = \""
                        << pki_.path("ca.pem")
                        << "\"\nbatch_frames = 8\nbatch_max_delay_ms = 300\n"
                           "[learning]\nmin_new_labels = 30\nsteps = 100\nbatch = 16\n"
                           "validation_share = 0.25\nmax_regression = 0.05\nseed = 1\n"
                           "replay_share = "
                        << replay_share << "\ntrainer = \"" << FRAMESCOPE_TRAIN
                        << "\"\n[learning.idle]\nno_frames_s = 3600\non_source_end = true\n"
                           "max_load = 1000\nmin_duration_s = 1\n"
                           "[control]\nsocket = \""
                        << Path("control.sock") << "\"\n";
    return path;
  }

  void StartDaemon(const std::string& config) {
    daemon_log_ = Path("daemon-" + std::to_string(++daemon_starts_) + ".log");
    daemon_ =
        framescope::testing::Spawn(FRAMESCOPED, {"--config", config}, daemon_log_, {kModelsEnv});
  }
  int StopDaemon() {
    ::kill(daemon_, SIGTERM);
    const int rc = Wait(daemon_);
    daemon_ = -1;
    return rc;
  }
  std::string Ctl(const std::string& args, int* rc = nullptr) {
    return RunCommand(
        std::string(FRAMESCOPECTL) + " --socket " + Path("control.sock") + " " + args + " 2>&1",
        rc);
  }
  std::string Q(const std::string& sql) const {
    return QueryText(Path(store_ + "/framescope.db"), sql.c_str());
  }

  // Streams phase `phase` (0-based) and waits for the retrain it triggers.
  PhaseResult RunPhase(int phase, double replay_share) {
    PhaseResult r;
    StartDaemon(WriteConfig("images:" + frames_->path() + "/" + kNames[phase], replay_share));
    const std::string phase_rows =
        "SELECT count(*) FROM models WHERE phase = " + std::to_string(phase + 1);
    const bool decided = Eventually(
        [&] { return Q(phase_rows) == "1" || ::waitpid(daemon_, nullptr, WNOHANG) == daemon_; },
        900s);
    EXPECT_TRUE(decided) << Slurp(daemon_log_);
    const std::string log = Slurp(daemon_log_);
    EXPECT_NE(log.find("retrain of phase " + std::to_string(phase + 1) + " (idle)"),
              std::string::npos)
        << log;
    EXPECT_EQ(StopDaemon(), 0) << log;
    const std::string row =
        Q("SELECT version || '|' || state || '|' || replay_frames || '|' || metrics FROM models "
          "WHERE phase = " +
          std::to_string(phase + 1));
    const auto bar1 = row.find('|'), bar2 = row.find('|', bar1 + 1), bar3 = row.find('|', bar2 + 1);
    EXPECT_NE(bar3, std::string::npos) << row << "\n" << log;
    if (bar3 == std::string::npos) return r;
    r.version = std::stoi(row.substr(0, bar1));
    r.state = row.substr(bar1 + 1, bar2 - bar1 - 1);
    r.replay_frames = std::stoi(row.substr(bar2 + 1, bar3 - bar2 - 1));
    r.metrics = Json::parse(row.substr(bar3 + 1));
    std::fprintf(stderr,
                 "replay %.1f, phase %d (%s): v%d %s, %d replayed; AP@50 on phase 1: %.3f (was "
                 "%.3f), on phase %d: %.3f (was %.3f); %s\n",
                 replay_share, phase + 1, kNames[phase], r.version, r.state.c_str(),
                 r.replay_frames, r.Candidate(1), r.Active(1), phase + 1, r.Candidate(phase + 1),
                 r.Active(phase + 1), r.metrics.value("decision", "").c_str());
    return r;
  }

  // The three phases; checks what holds with or without replay.
  // The worst loss of AP@50 on the first condition of any candidate
  // against the head it was compared with.
  static double WorstForgetting(const std::vector<PhaseResult>& results) {
    double worst = 0;
    for (std::size_t p = 1; p < results.size(); ++p)
      worst = std::max(worst, results[p].Active(1) - results[p].Candidate(1));
    return worst;
  }

  // The three phases, in a store of their own; checks what holds with or
  // without replay.
  std::vector<PhaseResult> RunArm(double replay_share) {
    store_ = replay_share > 0 ? "store-replay" : "store-no-replay";
    std::vector<PhaseResult> results;
    for (int phase = 0; phase < 3; ++phase) {
      results.push_back(RunPhase(phase, replay_share));
      const PhaseResult& r = results.back();
      if (phase == 0) {
        EXPECT_EQ(r.state, "active") << "the first head has nothing to beat";
        EXPECT_GT(r.Candidate(1), 0.3) << r.metrics.dump();
        continue;
      }
      // The head of the phase before ran on this phase's frames as they streamed.
      const std::string log = Slurp(daemon_log_);
      EXPECT_NE(log.find("detector_model_version " + std::to_string(results[phase - 1].version)),
                std::string::npos)
          << log;
      EXPECT_EQ(log.find("frames_detected 0\n"), std::string::npos) << log;
      EXPECT_EQ(r.replay_frames > 0, replay_share > 0);
    }
    return results;
  }

  static TempDir* frames_;
  TestPki pki_;
  TempDir dir_{"framescope-learning"};
  int port_ = 0;
  pid_t oracle_ = -1, daemon_ = -1;
  int daemon_starts_ = 0;
  std::string store_ = "store";
  std::string oracle_log_, daemon_log_;
};

TempDir* LearningE2E::frames_ = nullptr;

// One test, both arms: the comparison is the point (the run is
// deterministic: learning.seed, block-topk and the oracle are).
TEST_F(LearningE2E, ReplayHoldsOffForgettingThatTheGuardOtherwiseCatches) {
  const auto plain = RunArm(0.0);
  for (int phase = 1; phase < 3; ++phase) {
    const PhaseResult& r = plain[phase];
    // Every candidate learns its shift; the registry decides on the whole.
    EXPECT_GT(r.Candidate(phase + 1), r.Active(phase + 1)) << r.metrics.dump();
  }
  const auto results = RunArm(0.3);
  for (int phase = 1; phase < 3; ++phase) {
    const PhaseResult& r = results[phase];
    // The promoted head beats the one it replaced on the shifted condition,
    EXPECT_EQ(r.state, "active") << r.metrics.dump();
    EXPECT_GT(r.Candidate(phase + 1), r.Active(phase + 1)) << r.metrics.dump();
    // and keeps the first one within the documented margin.
    EXPECT_GE(r.Candidate(1), r.Active(1) - kForgettingMargin) << r.metrics.dump();
  }
  const double with = WorstForgetting(results), without = WorstForgetting(plain);
  std::fprintf(stderr, "worst loss on the first condition: %.3f with replay, %.3f without\n", with,
               without);
  EXPECT_LT(with, without);

  // framescopectl sees the same versions; a rollback swaps the model live,
  // between two frames, while the camera keeps going.
  StartDaemon(WriteConfig("images:" + frames_->path() + "/original", 0.3, "loop", "native"));
  ASSERT_TRUE(WaitForLog(daemon_log_, "started:", 60s)) << Slurp(daemon_log_);
  auto stats = [&] {
    const Json j = Json::parse(Ctl("--json stats"), nullptr, false);
    return j.is_object() ? j : Json::object();
  };
  const int last = results[2].version;
  ASSERT_TRUE(Eventually([&] { return stats().value("detector_model_version", 0) == last; }, 120s))
      << Slurp(daemon_log_);
  const Json list = Json::parse(Ctl("--json model list"));
  ASSERT_EQ(list["versions"].size(), 3u) << list.dump();
  EXPECT_EQ(list["active"], last);
  const std::string table = Ctl("model list");
  EXPECT_NE(table.find("VERSION"), std::string::npos) << table;
  int rc = 0;
  Ctl("model rollback 1", &rc);
  EXPECT_EQ(rc, 0);
  const auto captured = stats().value("frames_captured", 0);
  ASSERT_TRUE(Eventually([&] { return stats().value("detector_model_version", 0) == 1; }, 60s))
      << Slurp(daemon_log_);
  EXPECT_TRUE(Eventually([&] { return stats().value("frames_captured", 0) > captured + 10; }, 30s))
      << "capture went on";
  EXPECT_NE(Ctl("status").find("model v1"), std::string::npos);
  const std::string again = Ctl("model rollback 1", &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_NE(again.find("already active"), std::string::npos) << again;
  Ctl("model rollback 99", &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_EQ(Q("SELECT version FROM models WHERE state = 'active'"), "1");
  EXPECT_EQ(Q("SELECT state FROM models WHERE version = " + std::to_string(last)), "retired");
  EXPECT_EQ(StopDaemon(), 0);
  const std::string log = Slurp(daemon_log_);
  EXPECT_NE(log.find("model rolled back to v1 by the operator"), std::string::npos) << log;
}

}  // namespace
