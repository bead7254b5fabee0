// One retrain's data (learning/training_set.h) from phases of labelled frames
// whose JPEGs are real files.
#include "framescope/learning/training_set.h"

#include <gtest/gtest.h>

#include <map>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "../support/temp_dir.h"
#include "framescope/learning/replay.h"

namespace {

using framescope::learning::BuildTrainingSet;
using framescope::learning::Phase;
using framescope::learning::Split;

class TrainingSetTest : public ::testing::Test {
 protected:
  // Phase `number` of `n` frames with ids number * 1000 + i; value i.
  Phase MakePhase(int number, int n) {
    Phase p;
    p.number = number;
    for (int i = 0; i < n; ++i) {
      framescope::store::LabeledFrame f;
      f.id = number * 1000 + i;
      f.value = i;
      f.jpeg_path = dir_.path() + "/" + std::to_string(f.id) + ".jpg";
      cv::imwrite(f.jpeg_path, cv::Mat(48, 64, CV_8UC3, cv::Scalar(i, 40, 80)));
      f.labels.push_back({0, 0.9, 1, 2, 30, 40});  // a person
      f.labels.push_back({7, 0.8, 5, 5, 9, 9});    // a truck: not a learning class
      p.frames.push_back(f);
    }
    return p;
  }
  framescope::testing::TempDir dir_;
};

TEST_F(TrainingSetTest, SplitsHoldsOutAndReplaysByGamma) {
  framescope::config::LearningConfig c;
  c.validation_share = 0.2;
  c.replay_share = 0.3;
  c.replay_gamma = 0.7;
  c.max_train_frames = 1000;
  const std::vector<Phase> phases = {MakePhase(1, 100), MakePhase(2, 100), MakePhase(3, 100)};
  std::mt19937_64 rng(7);
  const auto set = BuildTrainingSet(phases, c, rng);
  EXPECT_EQ(set.new_frames, 80);
  EXPECT_EQ(set.validation_frames, 60);  // 20 of every phase
  EXPECT_EQ(set.unreadable_frames, 0);
  const int total = framescope::learning::ReplayTotal(80, 0.3);
  EXPECT_EQ(total, 34);
  EXPECT_EQ(set.replay_frames, total);
  const auto counts = framescope::learning::ReplayCounts(3, 0.7, total);
  std::map<int, int> replayed, held;
  std::set<std::int64_t> train_ids, validation_ids;
  for (const auto& e : set.entries) {
    EXPECT_EQ(e.width, 64);
    EXPECT_EQ(e.height, 48);
    ASSERT_EQ(e.boxes.size(), 1u) << "only learning.classes go in";
    EXPECT_EQ(e.boxes[0].class_id, 0);
    EXPECT_EQ(e.phase, e.frame_id / 1000);
    if (e.split == Split::kValidation) {
      ++held[e.phase];
      validation_ids.insert(e.frame_id);
      EXPECT_FALSE(e.replay);
    } else {
      train_ids.insert(e.frame_id);
      if (e.replay) ++replayed[e.phase];
      EXPECT_EQ(e.replay, e.phase != 3);
    }
  }
  EXPECT_EQ(replayed[1], counts[0]);
  EXPECT_EQ(replayed[2], counts[1]);
  EXPECT_EQ(held[1], 20);
  EXPECT_EQ(held[3], 20);
  for (std::int64_t id : validation_ids) EXPECT_FALSE(train_ids.count(id)) << id;

  // The validation frames are the same in the next retrain.
  std::mt19937_64 other(99);
  const auto again = BuildTrainingSet(phases, c, other);
  std::set<std::int64_t> validation_again;
  for (const auto& e : again.entries)
    if (e.split == Split::kValidation) validation_again.insert(e.frame_id);
  EXPECT_EQ(validation_again, validation_ids);
}

TEST_F(TrainingSetTest, CapThinsTheNewPhaseAndMissingJpegsAreCounted) {
  framescope::config::LearningConfig c;
  c.validation_share = 0.1;
  c.replay_share = 0.3;
  c.max_train_frames = 50;
  std::vector<Phase> phases = {MakePhase(1, 200)};
  phases[0].frames[0].jpeg_path = dir_.path() + "/gone.jpg";
  std::mt19937_64 rng(1);
  const auto set = BuildTrainingSet(phases, c, rng);
  // 50 * (1 - 0.3) = 35 chosen evenly from the 180 trainable frames; the
  // first of them is frame 0, whose JPEG is gone: left out and counted.
  EXPECT_EQ(set.new_frames, 34);
  EXPECT_EQ(set.unreadable_frames, 1);
  EXPECT_EQ(set.replay_frames, 0);  // no earlier phase
  EXPECT_EQ(set.validation_frames, 20);
  for (const auto& e : set.entries) EXPECT_NE(e.frame_id, 1000);
}

}  // namespace
