#include "framescope/valuation/backbone.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <opencv2/core.hpp>

#include "framescope/hal/source.h"

namespace framescope::valuation {
namespace {

const char* kVtest = "file:/usr/share/doc/opencv-doc/examples/data/vtest.avi";

TEST(Backbone, DefaultModelGives528FiniteFeaturesThatTrackTheScene) {
  config::BackboneConfig c;
  auto b = Backbone::Load(c, FRAMESCOPE_MODELS_DIR);
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(b->dim(), 528u);
  config::CameraConfig cam;
  cam.source = kVtest;
  cam.pace = config::Pace::kMax;
  auto src = hal::OpenSource(cam);
  ASSERT_TRUE(src.ok());
  hal::Frame f;
  std::vector<float> a(528), next(528), later(528);
  ASSERT_TRUE((*src)->Read(f).ok());
  ASSERT_TRUE(b->Extract(f.bgr, a).ok());
  ASSERT_TRUE((*src)->Read(f).ok());
  ASSERT_TRUE(b->Extract(f.bgr, next).ok());
  for (int i = 0; i < 300; ++i) ASSERT_TRUE((*src)->Read(f).ok());
  ASSERT_TRUE(b->Extract(f.bgr, later).ok());
  auto cosine = [](const std::vector<float>& x, const std::vector<float>& y) {
    double d = 0, nx = 0, ny = 0;
    for (std::size_t k = 0; k < x.size(); ++k) {
      d += double(x[k]) * double(y[k]);
      nx += double(x[k]) * double(x[k]);
      ny += double(y[k]) * double(y[k]);
    }
    return d / std::sqrt(nx * ny);
  };
  for (float v : a) ASSERT_TRUE(std::isfinite(v));
  // Consecutive frames of a fixed camera are nearly the same scene; 30 s
  // later the people have moved.
  EXPECT_GT(cosine(a, next), 0.98);
  EXPECT_LT(cosine(a, later), cosine(a, next));
}

// The head of learning/ reads the map the feature is pooled from.
TEST(Backbone, FeatureMapIsTheStride16MapTheFeaturePools) {
  config::BackboneConfig c;
  auto b = Backbone::Load(c, FRAMESCOPE_MODELS_DIR);
  ASSERT_TRUE(b.ok()) << b.status().message();
  cv::Mat frame(576, 768, CV_8UC3);
  cv::randu(frame, 0, 255);
  std::vector<float> pooled(b->dim());
  ASSERT_TRUE(b->Extract(frame, pooled).ok());
  const cv::Mat& map = b->feature_map();
  ASSERT_EQ(map.dims, 4);
  EXPECT_EQ(map.size[1], 528);
  EXPECT_EQ(map.size[2], 288 / 16);
  EXPECT_EQ(map.size[3], 384 / 16);
  const std::size_t cells = 18 * 24;
  for (std::size_t ch : {0u, 100u, 527u}) {
    double sum = 0;
    for (std::size_t k = 0; k < cells; ++k) sum += double(map.ptr<float>()[ch * cells + k]);
    EXPECT_NEAR(sum / double(cells), double(pooled[ch]), 1e-4) << ch;
  }
}

TEST(Backbone, MissingModelNamesTheKeyAndPath) {
  config::BackboneConfig c;
  c.model = "nope.onnx";
  auto b = Backbone::Load(c, "/nonexistent");
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), Code::kNotFound);
  EXPECT_EQ(b.status().message(),
            "valuation.backbone.model = \"nope.onnx\": cannot open '/nonexistent/nope.onnx': No "
            "such file or "
            "directory");
}

TEST(Backbone, AFileThatIsNotAModelIsRejected) {
  std::string path = ::testing::TempDir() + "/not-a-model.onnx";
  std::ofstream(path) << "this is text, not a protobuf";
  config::BackboneConfig c;
  c.model = path;
  auto b = Backbone::Load(c, "");
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), Code::kCorrupt);
  EXPECT_NE(b.status().message().find("is not an ONNX model OpenCV can load"), std::string::npos)
      << b.status().message();
}

TEST(Backbone, AnUnknownOutputLayerIsRejected) {
  config::BackboneConfig c;
  c.output = "no_such_layer";
  auto b = Backbone::Load(c, FRAMESCOPE_MODELS_DIR);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("valuation.backbone.output = \"no_such_layer\""),
            std::string::npos)
      << b.status().message();
}

}  // namespace
}  // namespace framescope::valuation

namespace framescope::valuation {
namespace {

TEST(Backbone, BuiltinThumbnailNeedsNoModel) {
  config::BackboneConfig c;
  c.model = "builtin:thumbnail";
  auto b = Backbone::Load(c, "/nonexistent");
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(b->dim(), 720u);
  cv::Mat frame(120, 160, CV_8UC3, cv::Scalar(0, 0, 255));  // red, BGR
  std::vector<float> f(720);
  ASSERT_TRUE(b->Extract(frame, f).ok());
  EXPECT_FLOAT_EQ(f[0], 0.0f);
  EXPECT_FLOAT_EQ(f[2], 1.0f);
}

}  // namespace
}  // namespace framescope::valuation
