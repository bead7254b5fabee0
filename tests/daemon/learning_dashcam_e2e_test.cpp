// The learning loop end to end on a moving camera: Udacity's highway drive
// (scenario/footage/), first as recorded at midday, then later frames of
// the drive at night (docs/conditions.md, highway.toml's night). The
// daemon's first model is the pretrained CenterNet head (learning.head);
// each phase's selected frames are labelled by framescope-oracle over TLS,
// and the real framescope-train adapts the head in the idle window after
// the file ends (learning_loop.h).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "framescope/evaluation/transform.h"
#include "learning_loop.h"

namespace {

using framescope::testing::LoopConfig;
using framescope::testing::PhaseResult;
using framescope::testing::Slurp;
using framescope::testing::TempDir;
namespace fs = std::filesystem;

const std::string kHighway =
    std::string(FRAMESCOPE_SOURCE_DIR) + "/scenario/footage/udacity-highway-day.mp4";
constexpr int kPhaseFrames = 160;
struct Condition {
  const char* name;
  const char* transform;
};
const Condition kPhases[] = {{"midday", ""},
                             {"night", "gain:0.38,gamma:1.8,noise:12,tint:0.85/1/1.15"}};

class LearningDashcamE2E : public framescope::testing::LearningLoop {
 protected:
  static void SetUpTestSuite() {
    frames_ = new TempDir("framescope-dashcam");
    cv::VideoCapture cap(kHighway);
    ASSERT_TRUE(cap.isOpened()) << kHighway;
    cv::Mat f;
    char name[32];
    for (int phase = 0; phase < 2; ++phase) {
      const std::string dir = frames_->path() + "/" + kPhases[phase].name;
      fs::create_directories(dir);
      auto t = framescope::scenario::Transform::Parse(kPhases[phase].transform);
      ASSERT_TRUE(t.ok()) << t.status().message();
      std::mt19937_64 rng(static_cast<std::uint64_t>(phase) + 1);
      for (int i = 0; i < kPhaseFrames; ++i) {
        ASSERT_TRUE(cap.read(f)) << "frame " << i << " of phase " << phase;
        ASSERT_TRUE(t->Apply(f, rng).ok());
        std::snprintf(name, sizeof name, "/%04d.jpg", i);
        ASSERT_TRUE(cv::imwrite(dir + name, f));
      }
    }
  }
  static void TearDownTestSuite() { delete frames_; }

  static LoopConfig Config(int phase) {
    LoopConfig c;
    c.source = "images:" + frames_->path() + "/" + kPhases[phase].name;
    // Cars, as the highway scenario: the oracle finds next to no people on
    // this drive, so a person AP would be one box's noise in the mean.
    c.learning = "head = \"centernet-head\"\nclasses = [2]\n";
    return c;
  }

  static TempDir* frames_;
};

TempDir* LearningDashcamE2E::frames_ = nullptr;

TEST_F(LearningDashcamE2E, TheFirstModelIsADetectorAndARetrainAdaptsItToTheNight) {
  std::vector<PhaseResult> results;
  for (int phase = 0; phase < 2; ++phase) {
    const auto t0 = std::chrono::steady_clock::now();
    results.push_back(RunPhase(phase, Config(phase), kPhases[phase].name));
    std::fprintf(stderr, "phase %d: %.0f s from start to decision\n", phase + 1,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    // The model that ran while the phase streamed found cars in it.
    const std::string log = Slurp(daemon_.log());
    EXPECT_EQ(log.find("frames_detected 0\n"), std::string::npos) << log;
    const int ran = phase == 1 && results[0].state == "active" ? results[0].version : 1;
    EXPECT_NE(log.find("detector_model_version " + std::to_string(ran)), std::string::npos) << log;
  }
  // v1 is the pretrained head, imported at the first start: before any
  // retrain it already detects on the drive's held-out midday frames.
  EXPECT_EQ(Q("SELECT phase || ' ' || note FROM models WHERE version = 1"),
            "0 imported from centernet-head");
  EXPECT_GE(results[0].Active(1), 0.3) << results[0].metrics.dump();
  // At night the model of the day falls off; the retrain on the night's
  // labelled frames is promoted and beats it there.
  const PhaseResult& night = results[1];
  EXPECT_EQ(night.state, "active") << night.metrics.dump();
  EXPECT_GT(night.Candidate(2), night.Active(2)) << night.metrics.dump();
}

}  // namespace
