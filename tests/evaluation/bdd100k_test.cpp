// The BDD100K MOT 2020 loader (scenario/bdd100k.h) on a fixture in that
// layout, built here: the paper's ordering from easy to hard, the
// stratified held-out records, the six-groups split, the boxes, the errors.
#include "framescope/evaluation/bdd100k.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "bdd100k_fixture.h"
#include "framescope/evaluation/scenario.h"

namespace {

using framescope::scenario::Bdd100kOptions;
using framescope::scenario::LoadBdd100k;
using framescope::testing::FixtureBox;
using framescope::testing::FixtureVideo;

std::string Root(const std::string& name) {
  const std::string root = ::testing::TempDir() + "/bdd-" + name;
  std::filesystem::remove_all(root);
  return root;
}

// Video names sort differently from their order by time of day.
std::vector<FixtureVideo> TimeVideos() {
  std::vector<FixtureVideo> v;
  const char* values[] = {"night",   "daytime",   "dawn/dusk", "daytime", "night",    "daytime",
                          "daytime", "dawn/dusk", "night",     "daytime", "dawn/dusk"};
  for (int i = 0; i < 11; ++i) v.push_back({"v" + std::to_string(10 + i), "timeofday", values[i]});
  v.push_back({"v99", "", ""});  // no attributes: undefined, last
  return v;
}

TEST(Bdd100k, OrdersRecordsEasyToHardAndHoldsOutEvenly) {
  const std::string root = Root("time");
  framescope::testing::WriteBdd100kFixture(root, TimeVideos(), 4);
  Bdd100kOptions o;
  o.root = root;
  o.domain = "time";
  o.phases = 3;
  o.validation_videos = 3;
  auto b = LoadBdd100k(o);
  ASSERT_TRUE(b.ok()) << b.status().message();
  // Daytime (5, by name), dawn/dusk (3), night (3), undefined (1).
  std::vector<std::string> order, values;
  for (const auto& r : b->records) {
    order.push_back(r.video);
    values.push_back(r.attribute);
  }
  EXPECT_EQ(order, (std::vector<std::string>{"v11", "v13", "v15", "v16", "v19", "v12", "v17", "v20",
                                             "v10", "v14", "v18", "v99"}));
  EXPECT_EQ(values.back(), "undefined");
  // Held out at (2k + 1) * 12 / 6 = 2, 6, 10: one daytime, one dawn/dusk,
  // one night record, in proportion to the whole.
  ASSERT_EQ(b->validation.size(), 3u);
  EXPECT_EQ(b->validation[0].segment.label, "v15 (daytime)");
  EXPECT_EQ(b->validation[1].segment.label, "v17 (dawn/dusk)");
  EXPECT_EQ(b->validation[2].segment.label, "v18 (night)");
  // Nine streamed records in three groups of three, in order.
  ASSERT_EQ(b->phases.size(), 3u);
  std::vector<std::vector<std::string>> groups;
  for (const auto& p : b->phases) {
    groups.emplace_back();
    for (const auto& s : p.segments) groups.back().push_back(s.label);
  }
  EXPECT_EQ(groups[0],
            (std::vector<std::string>{"v11 (daytime)", "v13 (daytime)", "v16 (daytime)"}));
  EXPECT_EQ(groups[1],
            (std::vector<std::string>{"v19 (daytime)", "v12 (dawn/dusk)", "v20 (dawn/dusk)"}));
  EXPECT_EQ(groups[2], (std::vector<std::string>{"v10 (night)", "v14 (night)", "v99 (undefined)"}));
  EXPECT_EQ(b->phases[1].name, "daytime + dawn/dusk");
  // A held-out record counts for the phase its place falls into.
  EXPECT_EQ(b->validation[0].phase, 1);
  EXPECT_EQ(b->validation[1].phase, 2);
  EXPECT_EQ(b->validation[2].phase, 3);
  EXPECT_EQ(b->phases[0].segments[0].source, "images:" + root + "/images/track/val/v11");
}

TEST(Bdd100k, BoxesBecomeCocoGroundTruth) {
  const std::string root = Root("boxes");
  std::vector<FixtureVideo> videos;
  for (int i = 0; i < 4; ++i) videos.push_back({"w" + std::to_string(i), "weather", "clear"});
  framescope::testing::WriteBdd100kFixture(
      root, videos, 3, "", {128, 72}, [](int v, int f, const cv::Mat&) {
        std::vector<FixtureBox> b = {{"car", 1.f * f, 2, 30, 40},
                                     {"pedestrian", 50, 10, 60, 40},
                                     {"traffic sign", 0, 0, 5, 5}};
        if (v == 0 && f == 2) b.push_back({"rider", 70, 10, 80, 50});
        return b;
      });
  Bdd100kOptions o;
  o.root = root;
  o.domain = "weather";
  o.phases = 2;
  o.validation_videos = 1;
  auto b = LoadBdd100k(o);
  ASSERT_TRUE(b.ok()) << b.status().message();
  const auto& seg = b->phases[0].segments[0];
  EXPECT_EQ(seg.label, "w0 (clear)");
  ASSERT_EQ(seg.truth.size(), 3u);
  EXPECT_EQ(seg.truth[2].frame, 2);
  ASSERT_EQ(seg.truth[2].boxes.size(), 3u) << "car, pedestrian and rider; no traffic sign";
  EXPECT_EQ(seg.truth[2].boxes[0].class_id, 2);
  EXPECT_EQ(seg.truth[2].boxes[0].x1, 2.f);
  EXPECT_EQ(seg.truth[2].boxes[1].class_id, 0);
  EXPECT_EQ(seg.truth[2].boxes[2].class_id, 0);
  EXPECT_EQ(framescope::scenario::Bdd100kCategoryToCoco("truck"), 7);
  EXPECT_EQ(framescope::scenario::Bdd100kCategoryToCoco("traffic light"), -1);
}

TEST(Bdd100k, ErrorsNameTheFile) {
  Bdd100kOptions o;
  o.root = Root("missing");
  auto b = LoadBdd100k(o);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("labels/box_track_20/val' (the MOT 2020 labels"),
            std::string::npos)
      << b.status().message();

  const std::string root = Root("broken");
  framescope::testing::WriteBdd100kFixture(root, TimeVideos(), 2);
  o.root = root;
  o.domain = "season";
  EXPECT_NE(LoadBdd100k(o).status().message().find("bdd100k.domain = \"season\""),
            std::string::npos);
  o.domain = "time";
  o.phases = 6;
  o.validation_videos = 20;
  EXPECT_NE(LoadBdd100k(o).status().message().find("12 videos in"), std::string::npos);
  o.phases = 3;
  o.validation_videos = 3;
  const std::string bad = root + "/labels/box_track_20/val/v13.json";
  std::ofstream(bad) << "{not json";
  EXPECT_NE(LoadBdd100k(o).status().message().find(bad + ": not a JSON array"), std::string::npos);
  std::ofstream(bad) << R"([{"name": "v13-0000009.jpg", "labels": []}])";
  EXPECT_NE(
      LoadBdd100k(o).status().message().find(bad + ": frame 0: image 'v13-0000009.jpg' is not in"),
      std::string::npos)
      << LoadBdd100k(o).status().message();
  std::ofstream(bad)
      << R"([{"name": "v13-0000001.jpg", "labels": [{"category": "car", "box2d": {"x1": 1}}]}])";
  EXPECT_NE(LoadBdd100k(o).status().message().find("frame 0: a box2d without numbers"),
            std::string::npos);
}

TEST(Bdd100k, AScenarioFileUsesTheLoader) {
  const std::string root = Root("scenario");
  framescope::testing::WriteBdd100kFixture(root, TimeVideos(), 2);
  const std::string text = R"([scenario]
name = "bdd-time"
methods = ["framescope:paper"]
[source_domain]
source = "file:/usr/share/doc/opencv-doc/examples/data/vtest.avi"
[bdd100k]
root = ")" + root + R"("
domain = "time"
phases = 3
validation_videos = 3
)";
  auto s = framescope::scenario::LoadScenarioString(text, "bdd.toml", "/");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->phases.size(), 3u);
  EXPECT_EQ(s->validation.segments.size(), 3u);
  EXPECT_EQ(s->validation.ground_truth, "dataset") << "the dataset's boxes, by default";
  auto both = framescope::scenario::LoadScenarioString(
      text + "[[phase]]\nsource = \"file:/x.avi\"\n", "bdd.toml", "/");
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.status().message().find("[bdd100k] makes the phases: remove the [[phase]]"),
            std::string::npos)
      << both.status().message();
}

}  // namespace
