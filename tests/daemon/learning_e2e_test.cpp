// The learning loop end to end, all real: vtest.avi in three photometric
// conditions (docs/conditions.md: original, dusk, fog) streams through
// framescoped, whose selected frames framescope-oracle labels over TLS on
// loopback; after each phase the file source ends, the idle window opens,
// and the daemon retrains with the real framescope-train, validates and
// promotes or rejects. Run with replay and without it. Then the live swap:
// a rollback reaches the valuation thread while the camera keeps going.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "framescope/evaluation/transform.h"
#include "learning_loop.h"

namespace {

using namespace std::chrono_literals;
using framescope::testing::Eventually;
using framescope::testing::LoopConfig;
using framescope::testing::PhaseResult;
using framescope::testing::Slurp;
using framescope::testing::TempDir;
using framescope::testing::WaitForLog;
using Json = nlohmann::json;
namespace fs = std::filesystem;

const std::string kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
constexpr int kPhaseFrames = 200;
// The project's conditions (docs/conditions.md).
const char* const kConditions[] = {"", "gain:0.45,gamma:1.6,noise:10", "haze:0.6,blur:1.5"};
const char* const kNames[] = {"original", "dusk", "fog"};
// How much AP@50 on the first condition a promoted head may lose against
// the head it replaced (docs/learning.md, "What the loop keeps").
constexpr double kForgettingMargin = 0.10;

class LearningE2E : public framescope::testing::LearningLoop {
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

  static LoopConfig Config(const std::string& phase_name, double replay_share) {
    LoopConfig c;
    c.source = "images:" + frames_->path() + "/" + phase_name;
    c.replay_share = replay_share;
    return c;
  }

  // AP@50 on the first condition of the head the arm ends with (the last
  // candidate if it was promoted, else the head it was compared with).
  // Forgetting is measured from the first head, which both arms share, to
  // this one: a step-by-step loss would charge the replay arm for having
  // kept more of the first condition before its last step.
  static double FirstConditionAtEnd(const std::vector<PhaseResult>& results) {
    const PhaseResult& last = results.back();
    return last.state == "active" ? last.Candidate(1) : last.Active(1);
  }

  // The three phases, in a store of their own; checks what holds with or
  // without replay.
  std::vector<PhaseResult> RunArm(double replay_share) {
    store_ = replay_share > 0 ? "store-replay" : "store-no-replay";
    std::vector<PhaseResult> results;
    for (int phase = 0; phase < 3; ++phase) {
      char label[32];
      std::snprintf(label, sizeof label, "replay %.1f", replay_share);
      results.push_back(RunPhase(phase, Config(kNames[phase], replay_share), label));
      const PhaseResult& r = results.back();
      if (phase == 0) {
        EXPECT_EQ(r.state, "active") << "the first head has nothing to beat";
        EXPECT_GT(r.Candidate(1), 0.3) << r.metrics.dump();
        continue;
      }
      // The head of the phase before ran on this phase's frames as they streamed.
      const std::string log = Slurp(daemon_.log());
      EXPECT_NE(log.find("detector_model_version " + std::to_string(results[phase - 1].version)),
                std::string::npos)
          << log;
      EXPECT_EQ(log.find("frames_detected 0\n"), std::string::npos) << log;
      EXPECT_EQ(r.replay_frames > 0, replay_share > 0);
    }
    return results;
  }

  static TempDir* frames_;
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
  const double with = FirstConditionAtEnd(results), without = FirstConditionAtEnd(plain);
  std::fprintf(stderr,
               "AP@50 on the first condition at the end: %.3f with replay, %.3f without (the "
               "first head %.3f)\n",
               with, without, results.front().Candidate(1));
  EXPECT_NEAR(results.front().Candidate(1), plain.front().Candidate(1), 1e-9) << "one first head";
  EXPECT_GT(with, without);

  // framescopectl sees the same versions; a rollback swaps the model live,
  // between two frames, while the camera keeps going.
  LoopConfig live = Config("original", 0.3);
  live.at_end = framescope::config::AtEnd::kLoop;
  live.pace = framescope::config::Pace::kNative;
  StartDaemon(WriteConfig(live));
  ASSERT_TRUE(WaitForLog(daemon_.log(), "started:", 60s)) << Slurp(daemon_.log());
  auto stats = [&] {
    const Json j = Json::parse(Ctl("--json stats"), nullptr, false);
    return j.is_object() ? j : Json::object();
  };
  const int last = results[2].version;
  ASSERT_TRUE(Eventually([&] { return stats().value("detector_model_version", 0) == last; }, 120s))
      << Slurp(daemon_.log());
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
      << Slurp(daemon_.log());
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
  const std::string log = Slurp(daemon_.log());
  EXPECT_NE(log.find("model rolled back to v1 by the operator"), std::string::npos) << log;
}

}  // namespace
