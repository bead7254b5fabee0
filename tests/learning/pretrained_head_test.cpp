// The first on-vehicle model, CenterNet's own output layers exported as a
// head (tools/models/export_head.py, centernet-head in the models
// directory), is already a detector: on real moving-camera footage it finds
// the cars the oracle (the same network at 512 x 512) finds, from the
// daemon's backbone pass at 384 x 288. A transposed tap, a swapped block or
// a wrong box unit in the export would make it find nothing.
#include <gtest/gtest.h>

#include <opencv2/videoio.hpp>

#include "framescope/learning/average_precision.h"
#include "framescope/learning/head.h"
#include "framescope/oracle/detector.h"
#include "framescope/valuation/backbone.h"

namespace framescope::learning {
namespace {

const std::string kModels = FRAMESCOPE_MODELS_DIR;
const std::string kHighway =
    std::string(FRAMESCOPE_SOURCE_DIR) + "/scenario/footage/udacity-highway-day.mp4";

TEST(PretrainedHead, FindsTheOraclesCarsOnHighwayFootage) {
  auto loaded = DetectionHead::Load(kModels + "/centernet-head/head.json");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  EXPECT_EQ(loaded->classes(), 80);
  EXPECT_EQ(loaded->box_encoding(), BoxEncoding::kEdgeDistances);
  auto head = loaded->WithClasses({0, 2});
  ASSERT_TRUE(head.ok());

  config::BackboneConfig bc;  // the daemon's default: centernet-backbone.onnx at 384 x 288
  auto backbone = valuation::Backbone::Load(bc, kModels);
  ASSERT_TRUE(backbone.ok()) << backbone.status().message();
  ASSERT_TRUE(backbone->SetMapOutput(head->backbone().output).ok());
  EXPECT_FALSE(backbone->SetMapOutput("no_such_output").ok());
  EXPECT_EQ(backbone->map_output(), "head_features") << "a refused name changes nothing";

  oracle::DetectorOptions o;
  o.model_path = kModels + "/centernet.onnx";
  auto oracle = oracle::Detector::Load(o);
  ASSERT_TRUE(oracle.ok()) << oracle.status().message();

  cv::VideoCapture cap(kHighway);
  ASSERT_TRUE(cap.isOpened()) << kHighway;
  std::vector<std::vector<Box>> truth, found;
  std::vector<float> pooled(backbone->dim());
  HeadScratch scratch;
  DecodeOptions decode;
  decode.score_threshold = 0.05f;  // AP sweeps the threshold
  cv::Mat frame;
  int cars = 0;
  for (int i = 0; cap.read(frame); ++i) {
    if (i % 20 != 10) continue;
    std::vector<Box> t;
    for (const auto& d : (*oracle)->Detect(frame)) {
      if (d.class_id != 0 && d.class_id != 2) continue;
      t.push_back({d.class_id, d.score, d.x1, d.y1, d.x2, d.y2});
      cars += d.class_id == 2;
    }
    truth.push_back(std::move(t));
    ASSERT_TRUE(backbone->Extract(frame, pooled).ok());
    const cv::Mat& m = backbone->feature_map();
    ASSERT_EQ(m.dims, 4);
    EXPECT_EQ(m.size[1], 128);
    EXPECT_EQ(m.size[2], 288 / 4);
    EXPECT_EQ(m.size[3], 384 / 4);
    found.push_back(head->Detect({m.ptr<float>(), m.size[1], m.size[2], m.size[3]}, frame.cols,
                                 frame.rows, decode, scratch));
  }
  ASSERT_EQ(truth.size(), 25u);
  ASSERT_GE(cars, 25) << "the oracle sees cars on the highway";
  const auto ap = AveragePrecision(found, truth, 2, 0.5f);
  ASSERT_TRUE(ap.defined);
  EXPECT_GE(ap.ap, 0.5) << "car AP@50 against the oracle";
  std::printf("pretrained head, car AP@50 against the oracle on %zu highway frames: %.3f\n",
              truth.size(), ap.ap);
}

}  // namespace
}  // namespace framescope::learning
