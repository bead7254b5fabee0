// framescope-train, the real binary, on real footage: vtest.avi frames
// labelled by the oracle's own detector (oracle/detector, the code the
// framescope-oracle server runs), written as JPEGs with a manifest.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <thread>

#include "framescope/learning/average_precision.h"
#include "framescope/learning/head.h"
#include "framescope/learning/manifest.h"
#include "framescope/oracle/detector.h"
#include "framescope/valuation/backbone.h"

extern char** environ;

namespace framescope::learning {
namespace {

const char* kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

struct Run {
  int exit_code = -1;
  std::string out, err;
};

// Runs framescope-train with `args`; when stop_after_line is set, sends
// SIGTERM once a stdout line starting with it appears.
Run Train(const std::vector<std::string>& args, const std::string& stop_after_line = "") {
  std::vector<std::string> all = {FRAMESCOPE_TRAIN, "--models-dir", FRAMESCOPE_MODELS_DIR};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  int out_pipe[2], err_pipe[2];
  EXPECT_EQ(::pipe2(out_pipe, O_CLOEXEC), 0);
  EXPECT_EQ(::pipe2(err_pipe, O_CLOEXEC), 0);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, out_pipe[1], 1);
  posix_spawn_file_actions_adddup2(&fa, err_pipe[1], 2);
  pid_t pid = 0;
  EXPECT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  Run r;
  std::thread errs([&] {
    char buf[4096];
    for (ssize_t n; (n = ::read(err_pipe[0], buf, sizeof buf)) > 0;)
      r.err.append(buf, static_cast<std::size_t>(n));
  });
  char buf[4096];
  bool stopped = false;
  for (ssize_t n; (n = ::read(out_pipe[0], buf, sizeof buf)) > 0;) {
    r.out.append(buf, static_cast<std::size_t>(n));
    if (!stop_after_line.empty() && !stopped &&
        r.out.find("\n" + stop_after_line) != std::string::npos) {
      ::kill(pid, SIGTERM);
      stopped = true;
    }
  }
  errs.join();
  ::close(out_pipe[0]);
  ::close(err_pipe[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

std::vector<Box> Labels(oracle::Detector& det, const cv::Mat& frame) {
  std::vector<Box> out;
  for (const auto& d : det.Detect(frame))
    if (d.class_id == 0 || d.class_id == 2)
      out.push_back({d.class_id, d.score, d.x1, d.y1, d.x2, d.y2});
  return out;
}

class TrainCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char tmpl[] = "/tmp/train_cli_test.XXXXXX";
    dir_ = mkdtemp(tmpl);
    oracle::DetectorOptions o;
    o.model_path = std::string(FRAMESCOPE_MODELS_DIR) + "/centernet.onnx";
    auto det = oracle::Detector::Load(o);
    ASSERT_TRUE(det.ok()) << det.status().message();
    cv::VideoCapture cap(kVtest);
    ASSERT_TRUE(cap.isOpened());
    // Every 4th frame: 160 for training (the first 640 frames), 30 held out
    // from the last 150.
    std::vector<ManifestEntry> entries;
    cv::Mat frame;
    for (int i = 0; cap.read(frame); ++i) {
      if (i % 4) continue;
      const bool held_out = i >= 645;
      if (!held_out && i >= 640) continue;
      ManifestEntry e;
      e.frame_id = i;
      e.image = dir_ + "/frame-" + std::to_string(i) + ".jpg";
      ASSERT_TRUE(cv::imwrite(e.image, frame));
      e.split = held_out ? Split::kValidation : Split::kTrain;
      e.phase = 1;
      e.width = frame.cols;
      e.height = frame.rows;
      e.boxes = Labels(**det, frame);
      (held_out ? held_out_ : train_).push_back(e);
      entries.push_back(e);
    }
    ASSERT_EQ(train_.size(), 160u);
    ASSERT_GE(held_out_.size(), 30u);
    ASSERT_TRUE(WriteManifest(dir_ + "/manifest.jsonl", entries).ok());
  }
  static void TearDownTestSuite() { std::system(("rm -rf " + dir_).c_str()); }

  // Person AP@50 of a head on the held-out frames against the oracle.
  static double HeldOutPersonAp(const DetectionHead& head) {
    config::BackboneConfig c;
    auto bb = valuation::Backbone::Load(c, FRAMESCOPE_MODELS_DIR);
    EXPECT_TRUE(bb.ok());
    std::vector<std::vector<Box>> dets, truth;
    std::vector<float> pooled(bb->dim());
    framescope::learning::HeadScratch scratch;
    DecodeOptions o;
    o.score_threshold = 0.05f;
    for (const auto& e : held_out_) {
      cv::Mat f = cv::imread(e.image);
      EXPECT_TRUE(bb->Extract(f, pooled).ok());
      const cv::Mat& m = bb->feature_map();
      dets.push_back(head.Detect({m.ptr<float>(), m.size[1], m.size[2], m.size[3]}, f.cols, f.rows,
                                 o, scratch));
      truth.push_back(e.boxes);
    }
    return AveragePrecision(dets, truth, 0).ap;
  }

  static std::string dir_;
  static std::vector<ManifestEntry> train_, held_out_;
};
std::string TrainCli::dir_;
std::vector<ManifestEntry> TrainCli::train_, TrainCli::held_out_;

TEST_F(TrainCli, TrainsAHeadThatFindsPeopleInFramesItNeverSaw) {
  auto r = Train({"--manifest", dir_ + "/manifest.jsonl", "--out", dir_ + "/a", "--steps", "300",
                  "--checkpoint-every", "50"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("start frames=160 steps=300"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("progress step=150 steps=300"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("done steps=300"), std::string::npos) << r.out;
  EXPECT_NE(::access((dir_ + "/a/train.json").c_str(), F_OK), -1);
  EXPECT_EQ(::access((dir_ + "/a/checkpoint.json").c_str(), F_OK), -1) << "removed when done";
  auto head = DetectionHead::Load(dir_ + "/a/head.json");
  ASSERT_TRUE(head.ok()) << head.status().message();
  EXPECT_EQ(head->class_ids(), (std::vector<int>{0, 2}));
  const double ap = HeldOutPersonAp(*head);
  std::printf("MEASURE held-out person AP@50 after 300 steps on 160 frames: %.3f\n", ap);
  EXPECT_GT(ap, 0.35);
  // A fresh head (zero weights) finds nothing: the AP above was learned.
  auto fresh =
      DetectionHead::Fresh({0, 2}, head->mean(), head->inv_std().cwiseInverse(), head->backbone());
  EXPECT_LT(HeldOutPersonAp(fresh), 0.01);

  // Warm start: 50 more steps from that head keep (or improve) it.
  r = Train({"--manifest", dir_ + "/manifest.jsonl", "--model", dir_ + "/a", "--out", dir_ + "/b",
             "--steps", "50"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto warm = DetectionHead::Load(dir_ + "/b/head.json");
  ASSERT_TRUE(warm.ok());
  EXPECT_EQ(warm->mean(), head->mean()) << "a warm start keeps the standardisation";
  EXPECT_GT(HeldOutPersonAp(*warm), ap - 0.1);
}

TEST_F(TrainCli, StoppedRunResumesToTheSameHead) {
  const std::vector<std::string> common = {
      "--manifest", dir_ + "/manifest.jsonl", "--steps", "60", "--checkpoint-every", "10", "--seed",
      "5"};
  auto with_out = [&](const std::string& out) {
    auto a = common;
    a.push_back("--out");
    a.push_back(out);
    return a;
  };
  auto straight = Train(with_out(dir_ + "/straight"));
  ASSERT_EQ(straight.exit_code, 0) << straight.err;
  auto stopped = Train(with_out(dir_ + "/resumed"), "progress step=20");
  ASSERT_EQ(stopped.exit_code, 75) << stopped.out << stopped.err;
  EXPECT_NE(stopped.out.find("stopped step="), std::string::npos) << stopped.out;
  EXPECT_EQ(::access((dir_ + "/resumed/head.json").c_str(), F_OK), -1) << "no head before the end";
  auto resumed = Train(with_out(dir_ + "/resumed"));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.out.find("resumed step="), std::string::npos) << resumed.out;
  auto a = DetectionHead::Load(dir_ + "/straight/head.json");
  auto b = DetectionHead::Load(dir_ + "/resumed/head.json");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->weights(), b->weights()) << "the resumed run took exactly the same steps";
}

TEST_F(TrainCli, BadInputGetsItsExitCodeAndANamedError) {
  { std::ofstream(dir_ + "/bad.jsonl") << FormatManifestLine(train_[0]) << "\n{\"image\": 3}\n"; }
  auto r = Train({"--manifest", dir_ + "/bad.jsonl", "--out", dir_ + "/bad"});
  EXPECT_EQ(r.exit_code, 65);
  EXPECT_NE(r.err.find(dir_ + "/bad.jsonl:2: 'image' is missing or has the wrong type"),
            std::string::npos)
      << r.err;

  ManifestEntry missing = train_[0];
  missing.image = dir_ + "/no-such.jpg";
  ASSERT_TRUE(WriteManifest(dir_ + "/missing.jsonl", {missing}).ok());
  r = Train({"--manifest", dir_ + "/missing.jsonl", "--out", dir_ + "/missing"});
  EXPECT_EQ(r.exit_code, 66);
  EXPECT_NE(r.err.find("no-such.jpg"), std::string::npos) << r.err;

  ManifestEntry validation_only = held_out_[0];
  ASSERT_TRUE(WriteManifest(dir_ + "/val.jsonl", {validation_only}).ok());
  r = Train({"--manifest", dir_ + "/val.jsonl", "--out", dir_ + "/val"});
  EXPECT_EQ(r.exit_code, 65) << "validation frames are never trained on";
  EXPECT_NE(r.err.find("no \"train\" lines"), std::string::npos) << r.err;

  r = Train({"--manifest", dir_ + "/manifest.jsonl", "--out", dir_ + "/x", "--steps", "0"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("framescope-train: --steps: Value 0 not in range 1 to 1000000"),
            std::string::npos)
      << r.err;
}

}  // namespace
}  // namespace framescope::learning
