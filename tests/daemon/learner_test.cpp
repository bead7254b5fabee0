// The learning thread (daemon/learner.h) on a real store, with the real
// backbone for validation and a trainer of the user's own: a shell script
// that follows the contract of docs/learning.md (progress lines, SIGTERM ->
// checkpoint and exit 75, head.json and train.json in --out). It shows
// min_new_labels, an idle window that opens, closes mid-training (pause)
// and opens again (resume), promotion, a failing trainer, and a daemon
// restart that finds the job on disk.
//
// The trainer child and the validation both run at nice 19: on a busy
// machine they wait for everything else, so every wait on their progress is
// bounded generously (minutes), never by what an idle machine needs.
#include "learner.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "../support/process.h"
#include "../support/temp_dir.h"
#include "framescope/store/store.h"
#include "framescope/store/upload_queue.h"

namespace {

using namespace std::chrono_literals;
using framescope::testing::Eventually;
using framescope::testing::Slurp;
using framescope::testing::TempDir;
namespace fs = std::filesystem;
namespace store = framescope::store;
using framescope::daemon::Learner;
using framescope::pipeline::DetectorModel;

constexpr const char* kTrainer = R"(#!/bin/sh
# A trainer of one's own (docs/learning.md): 60 steps of 0.1 s, long enough
# for an idle window to close in the middle even on a busy machine.
echo "$*" >> "$(dirname "$0")/calls"
out=""
while [ $# -gt 0 ]; do [ "$1" = "--out" ] && out="$2"; shift; done
[ -f "$(dirname "$0")/fail" ] && { echo "framescope-test-trainer: told to fail" >&2; exit 65; }
step=0
if [ -f "$out/checkpoint" ]; then step=$(cat "$out/checkpoint"); echo "resumed step=$step"; fi
trap 'echo $step > "$out/checkpoint"; echo "stopped step=$step"; exit 75' TERM
while [ $step -lt 60 ]; do
  step=$((step + 1)); echo "progress step=$step steps=60"; sleep 0.1
done
cp "$(dirname "$0")/head.json" "$out/head.json"
echo '{"steps": 30}' > "$out/train.json"
echo "done steps=60"
)";

class LearnerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    framescope::config::StoreConfig sc;
    sc.dir = Path("store");
    auto s = store::Store::Open(sc);
    ASSERT_TRUE(s.ok()) << s.status().message();
    store_ = std::move(s).value();
    auto q = store::UploadQueue::Open(sc.dir);
    ASSERT_TRUE(q.ok());
    queue_ = std::move(q).value();
    // The trainer, and the head it "trains": a fresh head for the default backbone.
    fs::create_directories(Path("trainer"));
    std::ofstream(Path("trainer/train.sh")) << kTrainer;
    ::chmod(Path("trainer/train.sh").c_str(), 0755);
    framescope::learning::BackboneInfo info{"centernet-backbone.onnx", "feature_map", 384, 288};
    const auto head = framescope::learning::DetectionHead::Fresh({0, 2}, Eigen::VectorXf::Zero(528),
                                                                 Eigen::VectorXf::Ones(528), info);
    ASSERT_TRUE(head.Save(Path("trainer/head.json")).ok());
    std::ofstream(Path("loadavg")) << "0.10 0.10 0.10 1/100 1\n";
    cv::VideoCapture cap("/usr/share/doc/opencv-doc/examples/data/vtest.avi");
    cv::Mat f;
    for (int i = 0; i < 4 && cap.read(f); ++i) {
      jpegs_.emplace_back();
      cv::imencode(".jpg", f, jpegs_.back());
    }
  }
  void TearDown() override { learner_.reset(); }

  std::string Path(const std::string& f) const { return dir_.path() + "/" + f; }

  // n frames selected and labelled in one upload, each with two people.
  void Label(int n) {
    for (int i = 0; i < n; ++i) {
      store::FrameRecord r{
          1, seq_++, 1700000000000 + static_cast<std::int64_t>(seq_), 1.0 * i, 1, 1, 0.1, 1};
      ASSERT_TRUE(store_->AddSelected(r, jpegs_[seq_ % jpegs_.size()]).ok());
    }
    auto claimed = queue_->Claim(static_cast<std::size_t>(n));
    ASSERT_TRUE(claimed.ok());
    std::vector<store::FrameOutcome> outcomes;
    for (const auto& f : *claimed) {
      store::FrameOutcome o{f.id, store::Outcome::kLabeled, {}, ""};
      o.labels.push_back({0, 0.9, 100, 100, 140, 220});
      o.labels.push_back({0, 0.8, 400, 150, 450, 280});
      outcomes.push_back(o);
    }
    ASSERT_TRUE(queue_->Finish({1700000000000, 100, 10, 5, 200, "oracle-1", ""}, outcomes).ok());
  }

  void StartLearner(const std::string& head = "") {
    Learner::Options o;
    o.learning.head = head;
    o.learning.min_new_labels = 30;
    o.learning.validation_share = 0.2;
    o.learning.steps = 30;
    o.learning.seed = 3;
    o.learning.trainer = Path("trainer/train.sh");
    o.learning.idle.no_frames_s = 1;
    o.learning.idle.min_duration_s = 0;
    o.learning.idle.on_source_end = false;
    o.trainer = o.learning.trainer;
    o.store_dir = Path("store");
    o.models_dir = FRAMESCOPE_MODELS_DIR;
    o.loadavg_path = Path("loadavg");
    o.power_supply_dir = Path("no-power-supply");
    o.frames_captured = [this] { return frames_.load(); };
    o.source_ended = [] { return false; };
    o.open_phase_evictions = [this] { return open_evictions_.load(); };
    o.install = [this](std::shared_ptr<const DetectorModel> m) {
      std::lock_guard lock(mu_);
      installed_.push_back(m ? m->version : 0);
    };
    auto l = Learner::Create(std::move(o));
    ASSERT_TRUE(l.ok()) << l.status().message();
    learner_ = std::move(l).value();
    learner_->Start();
  }

  std::string State() const { return learner_->StatusJson().value("state", ""); }
  // The trainer runs and has reported at least `step`.
  bool Training(int step) const {
    const auto j = learner_->StatusJson();
    return j.value("state", "").rfind("training", 0) == 0 && j.value("step", 0) >= step;
  }
  std::vector<std::int64_t> Installed() {
    std::lock_guard lock(mu_);
    return installed_;
  }
  // Camera frames keep arriving until `until` returns true (at most 300 s).
  bool WhileDriving(const std::function<bool()>& until) {
    return Eventually(
        [&] {
          frames_ += 5;
          return until();
        },
        300s);
  }

  TempDir dir_{"framescope-learner"};
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<store::UploadQueue> queue_;
  std::vector<std::vector<std::uint8_t>> jpegs_;
  std::uint64_t seq_ = 0;
  std::atomic<std::uint64_t> frames_{0};
  std::atomic<std::uint64_t> open_evictions_{0};
  std::mutex mu_;
  std::vector<std::int64_t> installed_;
  std::unique_ptr<Learner> learner_;
};

TEST_F(LearnerTest, PausesWhenTheWindowClosesResumesAndPromotes) {
  Label(20);
  StartLearner();
  learner_->RequestRetrain();
  ASSERT_TRUE(
      Eventually([&] { return State().rfind("waiting for labels (20 of 30", 0) == 0; }, 120s))
      << State();
  EXPECT_FALSE(fs::exists(Path("store/models/training/job.json")));

  Label(20);
  // Parked (no frame for 1 s): the retrain starts by itself.
  ASSERT_TRUE(Eventually([&] { return Training(5); }, 300s)) << State();
  EXPECT_TRUE(fs::exists(Path("store/models/training/job.json")));
  const std::string manifest = Slurp(Path("store/models/training/manifest.jsonl"));
  EXPECT_NE(manifest.find("\"split\":\"validation\""), std::string::npos) << manifest;
  // Frames arrive: the window closes, the trainer checkpoints and stops.
  ASSERT_TRUE(WhileDriving([&] { return State().find("paused at step") != std::string::npos; }))
      << State();
  const int paused_at = std::stoi(Slurp(Path("store/models/training/checkpoint")));
  EXPECT_GT(paused_at, 0);
  EXPECT_LT(paused_at, 60);
  EXPECT_TRUE(Installed().empty());
  // Parked again: it resumes from the checkpoint and finishes.
  ASSERT_TRUE(Eventually([&] { return learner_->StatusJson()["active_version"] == 1; }, 600s))
      << State();
  EXPECT_EQ(Installed(), std::vector<std::int64_t>{1});
  const std::string calls = Slurp(Path("trainer/calls"));
  EXPECT_EQ(std::count(calls.begin(), calls.end(), '\n'), 2) << "one run, one resume: " << calls;
  EXPECT_NE(calls.find("--steps 30"), std::string::npos) << calls;
  EXPECT_NE(calls.find("--input 384x288"), std::string::npos) << calls;
  EXPECT_EQ(calls.find("--model "), std::string::npos) << "no model to warm-start from";

  const auto before_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count() -
                         3600 * 1000;
  auto list = learner_->ListModels();
  ASSERT_TRUE(list.ok());
  const auto& v1 = (*list)["versions"][0];
  EXPECT_EQ(v1["state"], "active");
  EXPECT_EQ(v1["phase"], 1);
  // When it was made, in Unix milliseconds (it was 0 for every version once).
  EXPECT_GT(v1["created_at_ms"].get<std::int64_t>(), before_ms);
  EXPECT_EQ(v1["validation_frames"], 8);  // 0.2 of 40
  EXPECT_EQ(v1["train_frames"], 32);
  EXPECT_TRUE(fs::exists(v1["dir"].get<std::string>() + "/head.json"));
  EXPECT_TRUE(fs::exists(v1["dir"].get<std::string>() + "/metrics.json"));
  EXPECT_FALSE(fs::exists(Path("store/models/training")));
  // A fresh head detects nothing: AP 0 on 8 frames with people, defined.
  EXPECT_EQ(v1["map50"], 0.0);

  // A trainer that fails is recorded as rejected, so its labels are not retried.
  std::ofstream(Path("trainer/fail")) << "1";
  Label(40);
  learner_->RequestRetrain();
  // Its row is added as a candidate and then marked rejected: wait for the
  // second (a busy machine once read the first).
  ASSERT_TRUE(Eventually(
      [&] {
        const auto versions = learner_->ListModels()->at("versions");
        return versions.size() == 2 && versions[1]["state"] == "rejected";
      },
      300s))
      << State();
  const auto v2 = learner_->ListModels()->at("versions")[1];
  EXPECT_EQ(v2["state"], "rejected");
  EXPECT_EQ(v2["note"], "the trainer exited with status 65");
  EXPECT_EQ(learner_->StatusJson()["active_version"], 1);
  EXPECT_NE(Slurp(Path("trainer/calls")).find("--model " + v1["dir"].get<std::string>()),
            std::string::npos)
      << "warm start from the active version";
  learner_->RequestRetrain();
  ASSERT_TRUE(
      Eventually([&] { return State().rfind("waiting for labels (0 of 30", 0) == 0; }, 120s))
      << State();

  // Rollback: only to a version that can run.
  EXPECT_FALSE(learner_->Rollback(1).ok());  // already active
  auto bad = learner_->Rollback(2);          // rejected, and it has no head
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("head.json"), std::string::npos) << bad.status().message();
  // A version whose directory went (learning.keep_models) says so.
  fs::remove_all(v2["dir"].get<std::string>());
  auto gone = learner_->Rollback(2);
  ASSERT_FALSE(gone.ok());
  EXPECT_NE(gone.status().message().find("was removed (learning.keep_models = 10"),
            std::string::npos)
      << gone.status().message();
  EXPECT_EQ(learner_->StatusJson()["active_version"], 1);
}

TEST_F(LearnerTest, AQuotaTooSmallForMinNewLabelsStillRetrains) {
  Label(20);
  StartLearner();
  learner_->RequestRetrain();
  ASSERT_TRUE(
      Eventually([&] { return State().rfind("waiting for labels (20 of 30", 0) == 0; }, 120s))
      << State();
  // Retention had to evict labelled frames no retrain covered: 30 new
  // frames can never be on disk at once, so the 20 there are do.
  open_evictions_ = 4;
  learner_->RequestRetrain();
  ASSERT_TRUE(Eventually([&] { return learner_->StatusJson()["active_version"] == 1; }, 600s))
      << State();
  const auto v1 = learner_->ListModels()->at("versions")[0];
  EXPECT_EQ(v1["validation_frames"], 4);  // 0.2 of 20
  EXPECT_EQ(v1["train_frames"], 16);
  // The next phase waits for min_new_labels again until evictions move on.
  Label(5);
  learner_->RequestRetrain();
  ASSERT_TRUE(
      Eventually([&] { return State().rfind("waiting for labels (5 of 30", 0) == 0; }, 120s))
      << State();
}

TEST_F(LearnerTest, ImportsLearningHeadAsTheFirstVersion) {
  StartLearner(Path("trainer"));
  EXPECT_EQ(Installed(), std::vector<std::int64_t>{1});
  auto list = learner_->ListModels();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ((*list)["versions"].size(), 1u);
  EXPECT_EQ((*list)["versions"][0]["phase"], 0);
  EXPECT_EQ((*list)["versions"][0]["note"], "imported from " + Path("trainer"));
  learner_.reset();
  StartLearner(Path("trainer"));  // once: the store has an active version now
  EXPECT_EQ((*learner_->ListModels())["versions"].size(), 1u);
  learner_.reset();

  // A head made for another backbone is refused, naming the key.
  framescope::learning::BackboneInfo other{"centernet-backbone.onnx", "feature_map", 512, 384};
  fs::create_directories(Path("other"));
  ASSERT_TRUE(framescope::learning::DetectionHead::Fresh({0}, Eigen::VectorXf::Zero(528),
                                                         Eigen::VectorXf::Ones(528), other)
                  .Save(Path("other/head.json"))
                  .ok());
  TempDir fresh("framescope-learner-other");
  Learner::Options o;
  framescope::config::StoreConfig sc;
  sc.dir = fresh.path();
  ASSERT_TRUE(store::Store::Open(sc).ok());
  o.learning.head = Path("other");
  o.store_dir = fresh.path();
  o.models_dir = FRAMESCOPE_MODELS_DIR;
  auto refused = Learner::Create(o);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("learning.head = \"" + Path("other") +
                                            "\": it was made for backbone"),
            std::string::npos)
      << refused.status().message();
  EXPECT_NE(refused.status().message().find("at 512x384"), std::string::npos);
}

// learning.head = "centernet-head": a relative directory is one of the
// models directory; the pretrained head's 80 classes become learning.classes.
TEST_F(LearnerTest, ImportsThePretrainedHeadNarrowedToTheLearningClasses) {
  StartLearner("centernet-head");
  EXPECT_EQ(Installed(), std::vector<std::int64_t>{1});
  auto list = learner_->ListModels();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ((*list)["versions"].size(), 1u);
  const std::string dir = (*list)["versions"][0]["dir"].get<std::string>();
  auto head = framescope::learning::DetectionHead::Load(dir + "/head.json");
  ASSERT_TRUE(head.ok()) << head.status().message();
  EXPECT_EQ(head->class_ids(), (std::vector<int>{0, 2}));
  EXPECT_TRUE(head->lifted());
  EXPECT_EQ(head->backbone().output, "head_features");
}

TEST_F(LearnerTest, ARestartResumesTheJobOnDisk) {
  Label(40);
  StartLearner();
  ASSERT_TRUE(Eventually([&] { return Training(3); }, 300s)) << State();
  learner_.reset();  // as at a daemon stop: the trainer checkpoints
  const int stopped_at = std::stoi(Slurp(Path("store/models/training/checkpoint")));
  EXPECT_GT(stopped_at, 0);
  StartLearner();
  ASSERT_TRUE(Eventually([&] { return learner_->StatusJson()["active_version"] == 1; }, 600s))
      << State();
  const std::string calls = Slurp(Path("trainer/calls"));
  EXPECT_EQ(std::count(calls.begin(), calls.end(), '\n'), 2) << calls;
  auto list = learner_->ListModels();
  EXPECT_EQ((*list)["versions"].size(), 1u);
}

}  // namespace
