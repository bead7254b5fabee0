// Retention on a real store: what is kept for learning, what is evicted and
// in what order, and that a retrain after eviction sees the same held-out
// frames as before it (pipeline/include/framescope/pipeline/retention.h).
#include "framescope/pipeline/retention.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>

#include "../support/labelled_store.h"
#include "../support/sqlite_query.h"
#include "framescope/learning/replay.h"
#include "framescope/learning/training_set.h"

namespace framescope::pipeline {
namespace {

using framescope::testing::Candidate;
using framescope::testing::LabelledStore;
using framescope::testing::QueryText;
using learning::BuildTrainingSet;
using learning::Phase;
using learning::TrainingSet;
using store::Keep;

constexpr std::int64_t kNow = 1700000000000 + 3600 * 1000;  // an hour after the first frame

// A store whose frames are one real JPEG of exactly kJ bytes (padded with
// a COM segment), so the learning loop can read their size.
constexpr std::int64_t kJ = 1000;
struct Spool : LabelledStore {
  Spool() {
    std::vector<std::uint8_t> img;
    cv::imencode(".jpg", cv::Mat(8, 8, CV_8UC3, cv::Scalar(40, 90, 160)), img);
    EXPECT_LT(static_cast<std::int64_t>(img.size()) + 4, kJ);
    const std::size_t pad = static_cast<std::size_t>(kJ) - img.size() - 4;  // FF FE, length, bytes
    std::vector<std::uint8_t> com = {0xFF, 0xFE, static_cast<std::uint8_t>((pad + 2) >> 8),
                                     static_cast<std::uint8_t>((pad + 2) & 0xFF)};
    com.insert(com.end(), pad, 'x');
    img.insert(img.begin() + 2, com.begin(), com.end());  // after SOI
    jpeg = img;
  }
};

RetentionPolicy Policy(std::int64_t quota_bytes, bool learning) {
  RetentionPolicy p;
  p.store.quota_bytes = quota_bytes;
  p.learning.enabled = learning;
  p.learning.max_train_frames = 10;  // cap_new 7, replay total 3: small pools to see
  p.learning.validation_share = 0.2;
  return p;
}

std::vector<store::SpoolFrame> All(Spool& s) {
  auto r = s.store->Labeled(0, 1 << 30);
  EXPECT_TRUE(r.ok());
  return *r;
}

std::vector<Phase> PhasesAsTheLearnerReadsThem(Spool& s, const std::vector<std::int64_t>& cuts,
                                               std::int64_t last) {
  auto marked = s.models->MarkedPhases();
  EXPECT_TRUE(marked.ok());
  std::set<std::int64_t> numbers;
  for (const auto& m : *marked) numbers.insert(m.number);
  std::vector<Phase> phases;
  std::int64_t after = 0;
  for (std::size_t k = 0; k <= cuts.size(); ++k) {
    const std::int64_t up_to = k < cuts.size() ? cuts[k] : last;
    auto frames = s.models->Labeled(after, up_to);
    EXPECT_TRUE(frames.ok());
    const int number = static_cast<int>(k + 1);
    phases.push_back({number, *frames, numbers.count(number) > 0});
    after = up_to;
  }
  return phases;
}

std::set<std::int64_t> Split(const TrainingSet& set, learning::Split split, bool replay) {
  std::set<std::int64_t> ids;
  for (const auto& e : set.entries)
    if (e.split == split && (split == learning::Split::kValidation || e.replay == replay))
      ids.insert(e.frame_id);
  return ids;
}

TEST(Retention, WithoutLearningTheLowestValuedGoFirstDownToTheLowWaterMark) {
  Spool s;
  s.LabelBatch(100, 1000);                   // values 1000 .. 901
  const auto pending = s.Select(10, -5000);  // lower valued than any, never evicted
  const std::int64_t quota = 110 * kJ;       // high water at 99 frames, low at 88
  ASSERT_EQ(s.store->spool_bytes(), static_cast<std::uint64_t>(quota));
  auto r = RunRetention(*s.store, Policy(quota, false), kNow, {});
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->evicted_frames, 22u);  // 22 frames above the low-water mark
  EXPECT_EQ(s.store->spool_bytes(), static_cast<std::uint64_t>(88 * kJ));
  EXPECT_TRUE(r->short_of_low_water.empty()) << r->short_of_low_water;
  auto after = All(s);
  ASSERT_EQ(after.size(), 78u);
  // The 22 lowest-valued labelled frames went: every one left is worth more.
  double lowest_left = 1e9;
  for (const auto& f : after) lowest_left = std::min(lowest_left, f.value);
  EXPECT_DOUBLE_EQ(lowest_left, 1000 - 99 + 22);
  EXPECT_EQ(QueryText(s.dir.path() + "/framescope.db",
                      "SELECT count(*) FROM frames WHERE state = 'pending'"),
            "10");
  // Below the high-water mark a pass evicts nothing.
  auto again = RunRetention(*s.store, Policy(quota, false), kNow, {});
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->evicted_frames, 0u);
}

TEST(Retention, PendingFramesAreNeverEvictedAndTheShortfallSaysSo) {
  Spool s;
  s.Select(20, 0);
  auto r = RunRetention(*s.store, Policy(20 * kJ, false), kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->evicted_frames, 0u);
  EXPECT_NE(r->short_of_low_water.find("20 frame(s) waiting for labels"), std::string::npos)
      << r->short_of_low_water;
  EXPECT_EQ(s.store->spool_bytes(), static_cast<std::uint64_t>(20 * kJ));
}

TEST(Retention, EachClosedPhaseKeepsItsValidationAndReplayFramesAndTheOpenPhaseStays) {
  Spool s;
  const std::int64_t u1 = s.LabelBatch(50, 500);  // phase 1, values 500 .. 451
  ASSERT_TRUE(s.models->Add(Candidate(1, u1)).ok());
  const std::int64_t u2 = s.LabelBatch(30, 100);  // the open phase 2
  // What the learner would train phase 2 on, before anything is evicted.
  std::mt19937_64 rng(1);
  const auto policy = Policy(80 * kJ, true);  // full: above 72 frames, evict to 64
  const TrainingSet before =
      BuildTrainingSet(PhasesAsTheLearnerReadsThem(s, {u1}, u2), policy.learning, rng);

  auto phase1_before = *s.store->Labeled(0, u1);
  auto r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->phases_marked, 1u);
  auto phase1 = s.store->Labeled(0, u1);
  ASSERT_TRUE(phase1.ok());
  int validation = 0, replay = 0;
  for (const auto& f : *phase1) {
    validation += f.keep == Keep::kValidation;
    replay += f.keep == Keep::kReplay;
  }
  EXPECT_EQ(validation, 10);  // EvenlySpaced(50, 0.2)
  // Replay count at phase 2 with a full new phase: ReplayTotal(7, 0.3) = 3,
  // all from phase 1; the pool 2 (3 + 1).
  EXPECT_EQ(replay, 8);
  EXPECT_EQ(learning::ReplayTotal(7, 0.3), 3);
  // 16 frames above the low-water mark, all from phase 1's
  // unkept ones; the open phase untouched.
  EXPECT_EQ(r->evicted_frames, 16u);
  EXPECT_EQ(phase1->size(), 50u - 16u);
  auto open = s.store->Labeled(u1, u2);
  ASSERT_TRUE(open.ok());
  EXPECT_EQ(open->size(), 30u);
  // The evicted were phase 1's lowest valued frames that were not kept.
  double lowest_unkept_left = 1e9, highest_evicted = -1e9;
  std::set<std::int64_t> left;
  for (const auto& f : *phase1) {
    left.insert(f.id);
    if (f.keep == Keep::kNone) lowest_unkept_left = std::min(lowest_unkept_left, f.value);
  }
  for (const auto& f : phase1_before)
    if (!left.count(f.id)) highest_evicted = std::max(highest_evicted, f.value);
  EXPECT_LT(highest_evicted, lowest_unkept_left);

  // The same held-out frames and only kept frames for replay, now.
  const TrainingSet after =
      BuildTrainingSet(PhasesAsTheLearnerReadsThem(s, {u1}, u2), policy.learning, rng);
  EXPECT_EQ(Split(after, learning::Split::kValidation, false),
            Split(before, learning::Split::kValidation, false));
  EXPECT_EQ(after.unreadable_frames, 0);
  EXPECT_EQ(after.new_frames, before.new_frames);
  EXPECT_EQ(after.replay_frames, 3);
  std::set<std::int64_t> kept;
  for (const auto& f : *phase1)
    if (f.keep == Keep::kReplay) kept.insert(f.id);
  for (std::int64_t id : Split(after, learning::Split::kTrain, true))
    EXPECT_TRUE(kept.count(id)) << "replayed frame " << id << " is not kept";

  // A quota the open phase and the kept frames fill, while a retrain of the
  // whole open phase runs: every unkept closed-phase frame goes, the open
  // phase stays, and the pass says why the spool is still above the
  // low-water mark.
  // (A retrain that read the whole open phase: up to upload u2.)
  auto full = RunRetention(*s.store, Policy(40 * kJ, true), kNow, {true, u2});
  ASSERT_TRUE(full.ok());
  EXPECT_EQ(full->evicted_frames, 34u - 18u);
  EXPECT_EQ(full->evicted_open_phase, 0u);
  EXPECT_NE(full->short_of_low_water.find("open phase"), std::string::npos)
      << full->short_of_low_water;
  EXPECT_NE(full->short_of_low_water.find("18 frame(s) retained for learning"), std::string::npos)
      << full->short_of_low_water;
  // Without a retrain running, the open phase goes as the last resort,
  // lowest value first, down to the low-water mark (32 frames): 16 of 30.
  auto last = RunRetention(*s.store, Policy(40 * kJ, true), kNow, {});
  ASSERT_TRUE(last.ok());
  EXPECT_EQ(last->evicted_open_phase, 16u);
  EXPECT_TRUE(last->short_of_low_water.empty()) << last->short_of_low_water;
  auto open_left = s.store->Labeled(u1, u2);
  ASSERT_TRUE(open_left.ok());
  ASSERT_EQ(open_left->size(), 14u);
  for (const auto& f : *open_left) EXPECT_GE(f.value, 100 - 29 + 16) << "the highest valued stay";
}

TEST(Retention, ARunningRetrainKeepsOnlyTheOpenFramesItReads) {
  Spool s;
  const std::int64_t u1 = s.LabelBatch(10, 50);
  ASSERT_TRUE(s.models->Add(Candidate(1, u1)).ok());
  const std::int64_t read = s.LabelBatch(10, 20);  // in the running retrain's manifest
  s.LabelBatch(10, 30);                            // labelled after it started
  auto policy = Policy(24 * kJ, true);             // 30 frames: above 21.6, evict to 19.2
  policy.learning.validation_share = 0.5;
  policy.learning.replay_share = 0.9;  // phase 1 kept whole: only the open phase can go
  auto r = RunRetention(*s.store, policy, kNow, {true, read});
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->evicted_open_phase, 10u);
  auto in_manifest = s.store->Labeled(u1, read);
  ASSERT_TRUE(in_manifest.ok());
  EXPECT_EQ(in_manifest->size(), 10u) << "a frame the trainer reads was evicted";
  EXPECT_EQ(s.store->Labeled(read, 1 << 30)->size(), 0u);
}

TEST(Retention, PastTheBudgetTheOldestPhasesLowestReplayGoesFirstThenItsValidation) {
  Spool s;
  std::vector<std::int64_t> cuts;
  for (int p = 1; p <= 3; ++p) {
    cuts.push_back(s.LabelBatch(40, 1000.0 * p));
    ASSERT_TRUE(s.models->Add(Candidate(p, cuts.back())).ok());
  }
  auto policy = Policy(1 << 20, true);  // far from full: only the budget acts
  auto r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->phases_marked, 3u);
  EXPECT_EQ(r->phases_released, 0u);
  auto kept_of = [&](int phase, Keep k) {
    auto f = s.store->Labeled(phase == 1 ? 0 : cuts[static_cast<std::size_t>(phase - 2)],
                              cuts[static_cast<std::size_t>(phase - 1)]);
    EXPECT_TRUE(f.ok());
    int n = 0;
    for (const auto& x : *f) n += x.keep == k;
    return n;
  };
  for (int p = 1; p <= 3; ++p) EXPECT_EQ(kept_of(p, Keep::kValidation), 8) << p;
  const int replay_1 = kept_of(1, Keep::kReplay);
  ASSERT_GT(replay_1, 1);
  const auto c = s.store->Counts();
  ASSERT_TRUE(c.ok());
  // A budget one frame short of what is kept: one replay frame of phase 1
  // goes, and the phase keeps at most what is left from now on.
  policy.store.retain_learning_share =
      static_cast<double>(c->retained_bytes - kJ) / static_cast<double>(policy.store.quota_bytes);
  r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->phases_released, 1u);
  EXPECT_EQ(kept_of(1, Keep::kReplay), replay_1 - 1);
  EXPECT_EQ(kept_of(1, Keep::kValidation), 8);
  EXPECT_GT(kept_of(2, Keep::kReplay), 0);
  auto marked = s.store->MarkedPhases();
  ASSERT_TRUE(marked.ok());
  ASSERT_TRUE((*marked)[0].replay_cap.has_value());
  EXPECT_EQ(*(*marked)[0].replay_cap, replay_1 - 1);
  EXPECT_FALSE((*marked)[1].replay_cap.has_value());
  // Stable: the next pass neither marks nor releases anything.
  r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->phases_released, 0u);
  EXPECT_EQ(kept_of(1, Keep::kReplay), replay_1 - 1);
  // Not while a retrain may be reading them.
  policy.store.retain_learning_share = 0;
  r = RunRetention(*s.store, policy, kNow, {true});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->phases_released, 0u);
  EXPECT_EQ(kept_of(1, Keep::kValidation), 8);
  // A budget of nothing releases everything, oldest first, and marks
  // nothing again: a released phase stays released.
  r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(kept_of(1, Keep::kValidation), 0);
  EXPECT_EQ(kept_of(3, Keep::kValidation), 0);
  r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->phases_marked, 0u);
  EXPECT_EQ(kept_of(1, Keep::kValidation), 0);
  // Nor marks released replay frames again once the budget is back.
  policy.store.retain_learning_share = 1;
  r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(kept_of(1, Keep::kReplay), 0);
  EXPECT_EQ(kept_of(1, Keep::kValidation), 0);
}

TEST(Retention, TheAgeLimitEvictsOldUnkeptFramesWhateverTheFill) {
  Spool s;
  s.LabelBatch(10, 10);                      // captured at 1700000000000 + 0..9 ms
  s.next_captured_at_ms = kNow - 60 * 1000;  // a minute before "now"
  s.LabelBatch(5, 10);
  s.Select(3, 0);
  s.next_captured_at_ms = 1700000000000;  // old and pending: never evicted
  s.Select(2, 0);
  auto policy = Policy(1 << 20, false);
  policy.store.retain_max_age_hours = 0;
  auto r = RunRetention(*s.store, policy, kNow, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->evicted_frames, 0u) << "no age limit, far below the high-water mark";
  policy.store.retain_max_age_hours = 1;  // the first ten are 1 h old, less 0..9 ms
  r = RunRetention(*s.store, policy, kNow + 1000, {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->evicted_frames, 10u);
  EXPECT_EQ(r->evicted_for_age, 10u);
  EXPECT_EQ(All(s).size(), 5u);
  EXPECT_EQ(QueryText(s.dir.path() + "/framescope.db",
                      "SELECT count(*) FROM frames WHERE state = 'pending'"),
            "5");
}

}  // namespace
}  // namespace framescope::pipeline
