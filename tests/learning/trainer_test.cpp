#include "framescope/learning/trainer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <random>

#include "framescope/learning/average_precision.h"
#include "lifted_head.h"

namespace framescope::learning {
namespace {

// Synthetic frames: a 12 x 9 grid of 16 channels. Channel 0 lights up at a
// person's centre cell, channel 1 at a car's; channels 2-3 carry the log
// size everywhere, 4-5 the centre offset; the rest is noise. A linear head
// can learn all of it; a fresh one knows none of it.
struct Synthetic {
  std::vector<std::vector<float>> maps;
  std::vector<std::vector<Box>> boxes;
  std::vector<Targets> targets;
  std::vector<Example> examples;
};

constexpr int kC = 16, kGw = 12, kGh = 9, kFw = 384, kFh = 288;  // 32-pixel cells

Synthetic Make(int frames, std::uint64_t seed) {
  Synthetic s;
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0, 0.1f);
  std::uniform_int_distribution<int> gx(1, kGw - 2), gy(1, kGh - 2), count(0, 3);
  std::uniform_real_distribution<float> frac(0.2f, 0.8f), size(1.0f, 2.0f);
  const std::vector<int> classes = {0, 2};
  for (int f = 0; f < frames; ++f) {
    std::vector<float> map(static_cast<std::size_t>(kC * kGw * kGh));
    for (auto& v : map) v = noise(rng);
    std::vector<Box> boxes;
    const int n = count(rng);
    for (int i = 0; i < n; ++i) {
      const int x = gx(rng), y = gy(rng), cls = i % 2 ? 2 : 0;
      const float ox = frac(rng), oy = frac(rng), w = size(rng), h = size(rng) * 1.5f;
      const int cell = y * kGw + x;
      auto at = [&](int ch) -> float& {
        return map[static_cast<std::size_t>(ch * kGw * kGh + cell)];
      };
      at(cls == 0 ? 0 : 1) += 1;
      at(2) = std::log(w);
      at(3) = std::log(h);
      at(4) = ox;
      at(5) = oy;
      const float cx = (static_cast<float>(x) + ox) * 32, cy = (static_cast<float>(y) + oy) * 32;
      boxes.push_back({cls, 1, cx - w * 16, cy - h * 16, cx + w * 16, cy + h * 16});
    }
    s.maps.push_back(std::move(map));
    s.boxes.push_back(boxes);
    s.targets.push_back(EncodeTargets(s.boxes.back(), classes, kGw, kGh, kFw, kFh));
  }
  for (int f = 0; f < frames; ++f)
    s.examples.push_back({{s.maps[static_cast<std::size_t>(f)].data(), kC, kGh, kGw},
                          &s.targets[static_cast<std::size_t>(f)]});
  return s;
}

DetectionHead Fresh() {
  return DetectionHead::Fresh({0, 2}, Eigen::VectorXf::Zero(kC), Eigen::VectorXf::Ones(kC),
                              {"synthetic", "map", kFw, kFh});
}

double MeanAp(const DetectionHead& head, const Synthetic& s) {
  std::vector<std::vector<Box>> dets;
  HeadScratch scratch;
  DecodeOptions o;
  o.score_threshold = 0.05f;
  for (const auto& e : s.examples) dets.push_back(head.Detect(e.map, kFw, kFh, o, scratch));
  return (AveragePrecision(dets, s.boxes, 0).ap + AveragePrecision(dets, s.boxes, 2).ap) / 2;
}

TEST(HeadTrainer, LearnsSyntheticObjectsAndGeneralises) {
  auto train = Make(200, 1), test = Make(60, 2);
  TrainOptions o;
  o.learning_rate = 0.05f;
  HeadTrainer t(Fresh(), o);
  const double before = t.Loss(train.examples);
  EXPECT_LT(MeanAp(t.head(), test), 0.05) << "a fresh head detects nothing";
  for (int i = 0; i < 300; ++i) t.Step(train.examples);
  const double after = t.Loss(train.examples);
  EXPECT_LT(after, before / 3) << before << " -> " << after;
  EXPECT_GT(MeanAp(t.head(), test), 0.9);
  EXPECT_EQ(t.step(), 300);
}

// Reading a sample of 20 of the ~100 background cells per frame, the head
// still learns what it learns from every cell.
TEST(HeadTrainer, LearnsFromASampleOfTheBackground) {
  auto train = Make(200, 1), test = Make(60, 2);
  TrainOptions o;
  o.learning_rate = 0.05f;
  o.negative_cells = 20;
  HeadTrainer t(Fresh(), o);
  const double before = t.Loss(train.examples);
  for (int i = 0; i < 300; ++i) t.Step(train.examples);
  const double after = t.Loss(train.examples);
  EXPECT_LT(after, before / 3) << before << " -> " << after;
  EXPECT_GT(MeanAp(t.head(), test), 0.9);
}

// A map with no more background cells than negative_cells is read whole:
// the same steps, to the bit, as reading every cell (so the stride-16
// head's 432 cells train as before under the default of 512).
TEST(HeadTrainer, ASampleAsLargeAsTheBackgroundIsEveryCell) {
  auto train = Make(40, 4);
  TrainOptions all, large;
  all.batch = large.batch = 8;
  large.negative_cells = kGw * kGh;
  HeadTrainer a(Fresh(), all), b(Fresh(), large);
  for (int i = 0; i < 20; ++i) {
    a.Step(train.examples);
    b.Step(train.examples);
  }
  EXPECT_EQ(a.head().weights(), b.head().weights());
  EXPECT_EQ(a.head().bias(), b.head().bias());
}

TEST(HeadTrainer, ResumingFromACheckpointTakesTheSameSteps) {
  auto train = Make(50, 3);
  TrainOptions o;
  o.batch = 8;
  o.seed = 42;
  HeadTrainer straight(Fresh(), o);
  for (int i = 0; i < 20; ++i) straight.Step(train.examples);

  char tmpl[] = "/tmp/trainer_test.XXXXXX";
  const std::string dir = mkdtemp(tmpl);
  HeadTrainer first(Fresh(), o);
  for (int i = 0; i < 10; ++i) first.Step(train.examples);
  ASSERT_TRUE(first.SaveCheckpoint(dir + "/checkpoint.json").ok());
  HeadTrainer resumed(Fresh(), o);
  ASSERT_TRUE(resumed.LoadCheckpoint(dir + "/checkpoint.json").ok());
  EXPECT_EQ(resumed.step(), 10);
  for (int i = 0; i < 10; ++i) resumed.Step(train.examples);
  EXPECT_EQ(resumed.head().weights(), straight.head().weights());
  EXPECT_EQ(resumed.head().bias(), straight.head().bias());

  // Another seed, or another head's shape, is refused.
  TrainOptions other = o;
  other.seed = 43;
  HeadTrainer wrong_seed(Fresh(), other);
  EXPECT_FALSE(wrong_seed.LoadCheckpoint(dir + "/checkpoint.json").ok());
  HeadTrainer wrong_shape(
      DetectionHead::Fresh({0}, Eigen::VectorXf::Zero(kC), Eigen::VectorXf::Ones(kC),
                           {"synthetic", "map", kFw, kFh}),
      o);
  auto s = wrong_shape.LoadCheckpoint(dir + "/checkpoint.json");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("'weights'"), std::string::npos) << s.message();
  std::system(("rm -rf " + dir).c_str());
}

// The analytic gradient of focal + L1 against central differences of the
// loss, on biases and weights of every output kind.
TEST(HeadTrainer, GradientMatchesFiniteDifferences) {
  auto s = Make(6, 5);
  auto head = Fresh();
  std::mt19937_64 rng(9);
  std::normal_distribution<float> w(0, 0.3f);
  for (Eigen::Index i = 0; i < head.weights().size(); ++i) head.weights().data()[i] = w(rng);
  head.Fold();
  HeadTrainer t(head, TrainOptions{});
  Eigen::MatrixXf gw;
  Eigen::VectorXf gb;
  t.Gradient(s.examples, gw, gb);
  auto loss_with = [&](auto&& change) {
    DetectionHead h = head;
    change(h);
    h.Fold();
    return HeadTrainer(h, TrainOptions{}).Loss(s.examples);
  };
  const float eps = 1e-2f;
  // (output, channel): heat of both classes, then log w and dx.
  for (auto [o, c] : {std::pair{0, 0}, {1, 1}, {0, 7}, {2, 2}, {4, 4}}) {
    const double numeric = (loss_with([&](DetectionHead& h) { h.weights()(o, c) += eps; }) -
                            loss_with([&](DetectionHead& h) { h.weights()(o, c) -= eps; })) /
                           (2 * static_cast<double>(eps));
    EXPECT_NEAR(gw(o, c), numeric, 2e-2 + 2e-2 * std::abs(numeric)) << o << "," << c;
  }
  for (int o : {0, 1}) {
    const double numeric = (loss_with([&](DetectionHead& h) { h.bias()(o) += eps; }) -
                            loss_with([&](DetectionHead& h) { h.bias()(o) -= eps; })) /
                           (2 * static_cast<double>(eps));
    EXPECT_NEAR(gb(o), numeric, 2e-2 + 2e-2 * std::abs(numeric)) << o;
  }
}

// The same check for a lifted head with edge-distance boxes (the
// pretrained CenterNet head's kind): the gradient flows through the frozen
// lift's features, and all four box outputs are L1 on distances.
// The synthetic frames for a lifted edge-distance head of two branches
// over the kC channels: its examples, with targets in its own encoding.
struct LiftedSet {
  Synthetic frames;
  std::optional<DetectionHead> head;
  std::vector<Targets> targets;
  std::vector<Example> examples;
};

std::unique_ptr<LiftedSet> MakeLifted(int frames, std::uint64_t seed, std::uint64_t head_seed) {
  auto l = std::make_unique<LiftedSet>();
  l->frames = Make(frames, seed);
  std::vector<int> source;
  for (int f = 0; f < 2 * kC; ++f) source.push_back(f % kC);
  auto head = testing::LiftedHead({0, 2}, kC, source, head_seed, "edge-distances", 16.0f, kFw, kFh);
  if (!head.ok()) return nullptr;
  l->head = std::move(head).value();
  for (const auto& b : l->frames.boxes)
    l->targets.push_back(EncodeTargets(b, *l->head, kGw, kGh, kFw, kFh));
  for (std::size_t f = 0; f < l->frames.maps.size(); ++f)
    l->examples.push_back({{l->frames.maps[f].data(), kC, kGh, kGw}, &l->targets[f]});
  return l;
}

TEST(HeadTrainer, GradientOfALiftedEdgeDistanceHeadMatchesFiniteDifferences) {
  const auto set = MakeLifted(6, 5, 3);
  ASSERT_TRUE(set);
  const auto& head = set->head;
  const auto& examples = set->examples;
  HeadTrainer t(*head, TrainOptions{});
  Eigen::MatrixXf gw;
  Eigen::VectorXf gb;
  t.Gradient(examples, gw, gb);
  ASSERT_EQ(gw.cols(), 2 * kC);
  auto loss_with = [&](auto&& change) {
    DetectionHead h = *head;
    change(h);
    h.Fold();
    return HeadTrainer(h, TrainOptions{}).Loss(examples);
  };
  const float eps = 1e-2f;
  for (auto [o, c] : {std::pair{0, 0}, {1, 17}, {2, 3}, {3, 20}, {5, 31}}) {
    const double numeric = (loss_with([&](DetectionHead& h) { h.weights()(o, c) += eps; }) -
                            loss_with([&](DetectionHead& h) { h.weights()(o, c) -= eps; })) /
                           (2 * static_cast<double>(eps));
    EXPECT_NEAR(gw(o, c), numeric, 2e-2 + 2e-2 * std::abs(numeric)) << o << "," << c;
  }
}

// The sampled gradient is an unbiased estimate of the whole one: over many
// draws its mean comes to the gradient over every cell (without the
// background weight it would fall short by about the sampled share).
TEST(HeadTrainer, TheSampledGradientIsUnbiased) {
  const auto set = MakeLifted(6, 5, 3);
  ASSERT_TRUE(set);
  TrainOptions o;
  o.negative_cells = 20;  // of about 100 background cells a frame
  HeadTrainer t(*set->head, o);
  Eigen::MatrixXf full_w, w;
  Eigen::VectorXf full_b, b;
  t.Gradient(set->examples, full_w, full_b);
  Eigen::MatrixXf sum_w = Eigen::MatrixXf::Zero(full_w.rows(), full_w.cols());
  Eigen::VectorXf sum_b = Eigen::VectorXf::Zero(full_b.size());
  std::mt19937_64 rng(9);
  constexpr int kDraws = 2000;
  Eigen::MatrixXf first;
  for (int i = 0; i < kDraws; ++i) {
    t.SampledGradient(set->examples, w, b, rng);
    if (i == 0) first = w;
    sum_w += w;
    sum_b += b;
  }
  const Eigen::MatrixXf mean_w = sum_w / kDraws;
  const Eigen::VectorXf mean_b = sum_b / kDraws;
  EXPECT_GT((first - full_w).norm(), 0.05f * full_w.norm()) << "one draw is not the whole";
  EXPECT_LT((mean_w - full_w).norm(), 0.03f * full_w.norm());
  EXPECT_LT((mean_b - full_b).norm(), 0.03f * full_b.norm());
}

// ForwardAt reads the same features and gives the same logits as Forward
// at the cells it is given, for a lifted head (edges and corners
// included: the lift's zero padding) and a plain one.
TEST(DetectionHead, ForwardAtTheGivenCellsIsForwardThere) {
  const auto set = MakeLifted(1, 5, 3);
  ASSERT_TRUE(set);
  const std::vector<int> cells = {0, 11, 13, 50, kGw * kGh - kGw, kGw * kGh - 1, 13};
  for (const DetectionHead& head : {*set->head, Fresh()}) {
    HeadScratch all, at;
    head.Forward(set->examples[0].map, all);
    head.ForwardAt(set->examples[0].map, cells, at);
    ASSERT_EQ(at.logits.cols(), static_cast<Eigen::Index>(cells.size()));
    ASSERT_EQ(at.gathered.cols(), head.features());
    const auto f = head.Features(set->examples[0].map, all);
    for (std::size_t j = 0; j < cells.size(); ++j) {
      EXPECT_EQ(at.gathered.row(static_cast<Eigen::Index>(j)), f.row(cells[j])) << cells[j];
      for (int o = 0; o < head.outputs(); ++o)
        EXPECT_NEAR(at.logits(o, static_cast<Eigen::Index>(j)), all.logits(o, cells[j]), 1e-4f)
            << "output " << o << " cell " << cells[j];
    }
  }
}

// A lifted head (the pretrained kind) stops and resumes to the same head
// as a run that never stopped: the lift is frozen, so W, b, the moments,
// the step and the generator (which also draws the background sample) are
// the whole state.
class LiftedResume : public ::testing::TestWithParam<int> {};

TEST_P(LiftedResume, ToTheSameHead) {
  const auto set = MakeLifted(30, 7, 5);
  ASSERT_TRUE(set);
  const auto& head = set->head;
  const auto& examples = set->examples;
  TrainOptions o;
  o.batch = 8;
  o.seed = 11;
  o.negative_cells = GetParam();
  HeadTrainer straight(*head, o);
  for (int i = 0; i < 12; ++i) straight.Step(examples);
  char tmpl[] = "/tmp/trainer_test.XXXXXX";
  const std::string dir = mkdtemp(tmpl);
  HeadTrainer first(*head, o);
  for (int i = 0; i < 5; ++i) first.Step(examples);
  ASSERT_TRUE(first.SaveCheckpoint(dir + "/checkpoint.json").ok());
  HeadTrainer resumed(*head, o);
  ASSERT_TRUE(resumed.LoadCheckpoint(dir + "/checkpoint.json").ok());
  for (int i = 0; i < 7; ++i) resumed.Step(examples);
  EXPECT_EQ(resumed.head().weights(), straight.head().weights());
  EXPECT_EQ(resumed.head().bias(), straight.head().bias());
  EXPECT_NE(straight.head().weights(), head->weights()) << "the steps changed the head";
  std::system(("rm -rf " + dir).c_str());
}

INSTANTIATE_TEST_SUITE_P(EveryCellOrASample, LiftedResume, ::testing::Values(0, 20));

}  // namespace
}  // namespace framescope::learning
