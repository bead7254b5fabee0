// The three converted models load in OpenCV DNN and do their jobs on real
// footage: both detectors find people (COCO class 0) in vtest.avi.
#include <gtest/gtest.h>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <string>

namespace {

const std::string kModels = FRAMESCOPE_MODELS_DIR;

std::vector<cv::Mat> Frames() {
  cv::VideoCapture cap("/usr/share/doc/opencv-doc/examples/data/vtest.avi");
  std::vector<cv::Mat> out;
  cv::Mat f;
  for (int i = 0; cap.read(f); ++i)
    if (i % 100 == 50) out.push_back(f.clone());
  return out;
}

// Local maxima of a heatmap above `threshold` (CenterNet's peak picking).
int Peaks(const cv::Mat& heat, float threshold) {
  int n = 0;
  for (int y = 1; y + 1 < heat.rows; ++y)
    for (int x = 1; x + 1 < heat.cols; ++x) {
      float v = heat.at<float>(y, x);
      if (v < threshold) continue;
      bool peak = true;
      for (int dy = -1; dy <= 1 && peak; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if ((dy || dx) && heat.at<float>(y + dy, x + dx) > v) peak = false;
      n += peak;
    }
  return n;
}

TEST(Models, CenterNetDetectsPeopleInVtest) {
  auto net = cv::dnn::readNetFromONNX(kModels + "/centernet.onnx");
  auto frames = Frames();
  ASSERT_EQ(frames.size(), 8u);
  int frames_with_people = 0, total_people = 0, total_cars = 0;
  for (const cv::Mat& f : frames) {
    net.setInput(cv::dnn::blobFromImage(f, 1.0, cv::Size(512, 512), cv::Scalar(), true, false));
    std::vector<cv::Mat> outs;
    net.forward(outs, std::vector<cv::String>{"keypoints", "wh"});
    ASSERT_EQ(outs[0].size[1], 80);
    ASSERT_EQ(outs[0].size[2], 128);
    ASSERT_EQ(outs[1].size[1], 4);
    cv::Mat person(128, 128, CV_32F, outs[0].ptr<float>(0, 0));
    cv::Mat car(128, 128, CV_32F, outs[0].ptr<float>(0, 2));
    int people = Peaks(person, 0.3f);
    total_people += people;
    total_cars += Peaks(car, 0.3f);
    frames_with_people += people > 0;
  }
  // vtest.avi is a pedestrian scene: several people in every sampled frame, no cars.
  EXPECT_EQ(frames_with_people, 8);
  EXPECT_GE(total_people, 16);
  EXPECT_LT(total_cars, total_people / 4);
}

TEST(Models, NanoDetDetectsPeopleInVtest) {
  auto net = cv::dnn::readNetFromONNX(kModels + "/nanodet.onnx");
  auto frames = Frames();
  int frames_with_people = 0;
  for (const cv::Mat& f : frames) {
    // NanoDet's own preprocessing: BGR, mean (103.53, 116.28, 123.675), std ~57.4.
    net.setInput(cv::dnn::blobFromImage(f, 1 / 57.375, cv::Size(416, 416),
                                        cv::Scalar(103.53, 116.28, 123.675), false, false));
    std::vector<cv::Mat> outs;
    net.forward(outs, std::vector<cv::String>{"cls8", "cls16", "cls32", "box8", "box16", "box32"});
    ASSERT_EQ(outs[0].size[1], 52 * 52);
    ASSERT_EQ(outs[0].size[2], 80);
    ASSERT_EQ(outs[3].size[2], 44);
    float best = 0;
    for (int level = 0; level < 3; ++level)
      for (int i = 0; i < outs[level].size[1]; ++i)
        best = std::max(best, outs[level].ptr<float>(0, i)[0]);
    frames_with_people += best > 0.4f;
  }
  EXPECT_GE(frames_with_people, 7);
}

// The maps follow the input size (valuation.backbone.input_* are multiples
// of 32: the head's path joins stride-32 and stride-16 maps), stride 16 for
// the valuation and stride 4 for the head.
TEST(Models, BackboneGivesAStride16MapOf528ChannelsAndAStride4MapOf128) {
  auto net = cv::dnn::readNetFromONNX(kModels + "/centernet-backbone.onnx");
  cv::Mat f = Frames()[0];
  for (cv::Size size : {cv::Size(384, 288), cv::Size(320, 256), cv::Size(224, 224)}) {
    net.setInput(cv::dnn::blobFromImage(f, 1.0, size, cv::Scalar(), true, false));
    std::vector<cv::Mat> outs;
    net.forward(outs, std::vector<cv::String>{"feature_map", "head_features"});
    ASSERT_EQ(outs.size(), 2u) << size;
    ASSERT_EQ(outs[0].dims, 4) << size;
    EXPECT_EQ(outs[0].size[1], 528) << size;
    EXPECT_EQ(outs[0].size[2], size.height / 16) << size;
    EXPECT_EQ(outs[0].size[3], size.width / 16) << size;
    ASSERT_EQ(outs[1].dims, 4) << size;
    EXPECT_EQ(outs[1].size[1], 128) << size;
    EXPECT_EQ(outs[1].size[2], size.height / 4) << size;
    EXPECT_EQ(outs[1].size[3], size.width / 4) << size;
  }
}

}  // namespace
