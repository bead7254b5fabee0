// The oracle's detector on real footage: people in vtest.avi, boxes inside
// the image and person-shaped, NMS applied, bad bytes refused.
#include "framescope/oracle/detector.h"

#include <gtest/gtest.h>

#include "../support/jpeg_header.h"
#include "oracle_support.h"

namespace {

using namespace framescope::oracle;
using framescope::Code;
using framescope::testing::VtestJpegs;

std::unique_ptr<Detector> Load(float threshold) {
  DetectorOptions o;
  o.model_path = std::string(FRAMESCOPE_MODELS_DIR) + "/centernet.onnx";
  o.score_threshold = threshold;
  auto d = Detector::Load(o);
  EXPECT_TRUE(d.ok()) << d.status().message();
  return d.ok() ? std::move(d).value() : nullptr;
}

TEST(Detector, FindsPeopleInVtestWithPersonShapedBoxes) {
  auto det = Load(0.3f);
  ASSERT_TRUE(det);
  EXPECT_EQ(det->version().rfind("centernet-mbv3-", 0), 0u);
  EXPECT_EQ(det->version().size(), std::string("centernet-mbv3-").size() + 12);
  auto jpegs = VtestJpegs(6, 120);
  ASSERT_EQ(jpegs.size(), 6u);
  int people = 0, tall = 0;
  for (const auto& j : jpegs) {
    auto d = det->DetectEncoded(j);
    ASSERT_TRUE(d.ok()) << d.status().message();
    for (std::size_t i = 0; i < d->size(); ++i) {
      const Detection& a = (*d)[i];
      EXPECT_GE(a.x1, 0);
      EXPECT_GE(a.y1, 0);
      EXPECT_LE(a.x2, 768);  // vtest.avi is 768x576
      EXPECT_LE(a.y2, 576);
      EXPECT_LT(a.x1, a.x2);
      EXPECT_LT(a.y1, a.y2);
      EXPECT_GE(a.score, 0.3f);
      if (i > 0) {
        EXPECT_LE(a.score, (*d)[i - 1].score);  // best first
      }
      for (std::size_t k = 0; k < i; ++k)
        if ((*d)[k].class_id == a.class_id) {
          EXPECT_LE(Iou((*d)[k], a), 0.5f);  // NMS
        }
      if (a.class_id == 0 && a.score >= 0.4f) {
        ++people;
        tall += (a.y2 - a.y1) > (a.x2 - a.x1);  // pedestrians are taller than wide
      }
    }
  }
  EXPECT_GE(people, 6 * 3);
  EXPECT_GE(tall, people * 8 / 10);
}

TEST(Detector, AHigherThresholdKeepsASubset) {
  auto lo = Load(0.3f), hi = Load(0.6f);
  ASSERT_TRUE(lo && hi);
  auto j = VtestJpegs(1)[0];
  auto a = lo->DetectEncoded(j);
  auto b = hi->DetectEncoded(j);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(b->size(), a->size());
  for (const Detection& d : *b) EXPECT_GE(d.score, 0.6f);
}

TEST(Detector, RefusesWhatIsNotAJpeg) {
  auto det = Load(0.3f);
  ASSERT_TRUE(det);
  const std::uint8_t png[] = {0x89, 'P', 'N', 'G', 0, 0};
  EXPECT_EQ(det->DetectEncoded(png).status().code(), Code::kCorrupt);
  std::vector<std::uint8_t> garbage = {0xFF, 0xD8, 0xFF, 0x00, 1, 2, 3};
  auto r = det->DetectEncoded(garbage);
  EXPECT_EQ(r.status().code(), Code::kCorrupt) << r.status().message();
}

// Issue 21: a tiny JPEG declaring 20000 x 20000 cost 5.8 s and 1.2 GB and
// was answered as an image; the first 1000 bytes of a JPEG were "labelled"
// as an image with nothing in it. Both are refused before decoding (the
// size check comes first, so the message is the size's), with what is wrong.
TEST(Detector, AHugeOrTruncatedJpegIsRefusedBeforeDecoding) {
  auto det = Load(0.3f);
  ASSERT_TRUE(det);
  const auto jpeg = VtestJpegs(1)[0];
  ASSERT_GT(jpeg.size(), 8000u);
  auto huge = jpeg;
  ASSERT_TRUE(framescope::testing::DeclareJpegSize(huge, 20000, 20000));
  auto r = det->DetectEncoded(huge);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Code::kCorrupt);
  EXPECT_EQ(r.status().message(), "JPEG of 20000x20000 pixels: over the limit of 40000000");
  const std::vector<std::uint8_t> first_1000(jpeg.begin(), jpeg.begin() + 1000);
  auto cut = det->DetectEncoded(first_1000);
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.status().message(), "truncated JPEG: 1000 bytes without the end-of-image marker");
  EXPECT_TRUE(det->DetectEncoded(jpeg).ok()) << "and the whole JPEG is still labelled";
}

TEST(Detector, AMissingModelIsAClearError) {
  DetectorOptions o;
  o.model_path = "/nonexistent/centernet.onnx";
  auto d = Detector::Load(o);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("/nonexistent/centernet.onnx"), std::string::npos);
}

}  // namespace
