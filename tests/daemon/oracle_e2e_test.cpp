// framescoped and framescope-oracle as real processes over real TLS on
// loopback, on real footage: every selected frame ends labelled with
// exactly what the detector says about its JPEG, through an oracle that
// starts late, dies mid-batch, and a daemon killed with -9 mid-upload.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "../support/net.h"
#include "../support/oracle_daemon.h"
#include "../support/process.h"
#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"
#include "../support/tls.h"
#include "../support/vtest_images.h"
#include "framescope/oracle/detector.h"
#include "framescope/store/store.h"
#include "framescope/store/upload_queue.h"

namespace {

using namespace std::chrono_literals;
using framescope::testing::DaemonProcess;
using framescope::testing::Eventually;
using framescope::testing::FreePort;
using framescope::testing::OracleProcess;
using framescope::testing::QueryText;
using framescope::testing::Slurp;
using framescope::testing::TempDir;
using framescope::testing::TestPki;
using framescope::testing::WaitForLog;
namespace fs = std::filesystem;

const std::string kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

class OracleE2E : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(pki_.ok()); }
  void TearDown() override {
    daemon_.Kill();
    oracle_.Kill();
  }

  std::string Path(const std::string& f) const { return dir_.path() + "/" + f; }

  // The oracle as a fleet runs it: one token per vehicle (this daemon is
  // car-7), reread on SIGHUP.
  void StartOracle(int port) {
    const std::string log = Path("oracle-" + std::to_string(++oracle_starts_) + ".log");
    std::ofstream(Path("tokens.txt")) << "car-7 " << TestPki::token() << "\ncar-8 another-token\n";
    oracle_log_ = log;
    ASSERT_TRUE(oracle_.Start(pki_, port, log, Path("tokens.txt"))) << Slurp(log);
  }
  void KillOracle() { oracle_.Kill(); }

  // The first `n` frames of vtest.avi as JPEG files, for a shorter stream.
  std::string ImagesDir(int n) {
    return "images:" + framescope::testing::WriteVtestJpegs(Path("images"), n);
  }

  std::string WriteConfig(const std::string& source, int port) {
    const std::string path = Path("framescope.toml");
    std::ofstream(path) << "[camera]\nsource = \"" << source
                        << "\"\npace = \"max\"\nat_end = \"exit\"\n"
                           "[selection]\nrate = 0.1\nblock_frames = 50\n"
                           "[store]\ndir = \""
                        << Path("store") << "\"\n[oracle]\n"
                        << framescope::testing::OracleConfigLines(pki_, port)
                        << "batch_frames = 4\nbatch_max_delay_ms = 300\nbackoff_max_ms = 1000\n"
                           "drain_timeout_ms = 180000\n[fleet]\nvehicle_id = \"car-7\"\n"
                           "[control]\nsocket = \""
                        << Path("control.sock") << "\"\n";
    return path;
  }

  void StartDaemon(const std::string& config) { daemon_.Start(config, dir_.path()); }
  int WaitDaemon() { return daemon_.Wait(); }
  void KillDaemon() { daemon_.Kill(); }

  std::string Db() const { return dir_.path() + "/store/framescope.db"; }
  std::string Q(const std::string& sql) const { return QueryText(Db(), sql.c_str()); }
  int Count(const std::string& where) const {
    return std::stoi(Q("SELECT count(*) FROM frames WHERE " + where));
  }

  // Every frame labelled, with exactly what the detector finds in its JPEG
  // (so nothing was labelled twice or from another frame); returns the
  // person detections at score >= 0.4 per frame.
  double CheckLabelsMatchTheDetector() {
    const int frames = Count("1");
    EXPECT_GT(frames, 0);
    EXPECT_EQ(Count("state = 'labeled'"), frames) << Q("SELECT group_concat(state) FROM frames");
    framescope::oracle::DetectorOptions o;
    o.model_path = std::string(FRAMESCOPE_MODELS_DIR) + "/centernet.onnx";
    auto det = std::move(framescope::oracle::Detector::Load(o)).value();
    auto queue = std::move(framescope::store::UploadQueue::Open(Path("store"))).value();
    int people = 0;
    for (int id = 1; id <= frames; ++id) {
      const std::string path =
          Path("store/") + Q("SELECT jpeg_path FROM frames WHERE id = " + std::to_string(id));
      std::ifstream in(path, std::ios::binary);
      std::vector<std::uint8_t> jpeg{std::istreambuf_iterator<char>(in), {}};
      auto direct = det->DetectEncoded(jpeg);
      EXPECT_TRUE(direct.ok()) << path;
      auto labels = queue->LabelsOf(id);
      EXPECT_TRUE(labels.ok());
      EXPECT_EQ(labels->size(), direct->size()) << "frame " << id;
      for (std::size_t k = 0; k < std::min(labels->size(), direct->size()); ++k) {
        const auto& l = (*labels)[k];
        const auto& d = (*direct)[k];
        EXPECT_EQ(l.class_id, d.class_id) << id << "/" << k;
        EXPECT_NEAR(l.score, d.score, 1e-4) << id << "/" << k;
        EXPECT_NEAR(l.x1, d.x1, 0.05) << id << "/" << k;
        EXPECT_NEAR(l.y2, d.y2, 0.05) << id << "/" << k;
        people += l.class_id == 0 && l.score >= 0.4f;
      }
    }
    return frames > 0 ? static_cast<double>(people) / frames : 0;
  }

  TestPki pki_;
  TempDir dir_{"framescope-e2e"};
  OracleProcess oracle_;
  DaemonProcess daemon_;
  int oracle_starts_ = 0;
  std::string oracle_log_;
};

TEST_F(OracleE2E, EverySelectedFrameOfVtestEndsLabelledWithItsPeople) {
  const int port = FreePort();
  StartOracle(port);
  StartDaemon(WriteConfig("file:" + kVtest, port));
  ASSERT_EQ(WaitDaemon(), 0) << Slurp(daemon_.log());
  const int frames = Count("1");
  EXPECT_GE(frames, 70);  // 10% of 795
  EXPECT_LE(frames, 85);
  const double people_per_frame = CheckLabelsMatchTheDetector();
  EXPECT_GE(people_per_frame, 3.0);
  std::fprintf(stderr, "%d frames labelled, %.2f people (score >= 0.4) per frame\n", frames,
               people_per_frame);
  // Bandwidth is measured: the uploads table accounts for every byte.
  EXPECT_GT(std::stoll(Q("SELECT sum(bytes_up) FROM uploads")),
            std::stoll(Q("SELECT sum(jpeg_bytes) FROM frames")));
  const std::string log = Slurp(daemon_.log());
  EXPECT_NE(log.find("uplink: batch of"), std::string::npos);
  EXPECT_NE(log.find("frames_labeled " + std::to_string(frames)), std::string::npos) << log;
  EXPECT_EQ(log.find(TestPki::token()), std::string::npos) << "the token must never be logged";
  // The oracle logged one line per request, with its batch size and latency.
  const std::string olog = Slurp(oracle_log_);
  EXPECT_NE(olog.find("POST /v2/models/framescope-oracle/infer 200 images=4"), std::string::npos);
  EXPECT_NE(olog.find("latency_ms="), std::string::npos);
  // Each line names the vehicle (its token's) and the camera (the file's).
  EXPECT_NE(olog.find("vehicle=car-7 camera=vtest"), std::string::npos) << olog;
  EXPECT_EQ(olog.find("vehicle=-"), std::string::npos) << olog;
  EXPECT_NE(log.find("oracle https://127.0.0.1:" + std::to_string(port) +
                     " as vehicle car-7, camera vtest"),
            std::string::npos)
      << log;
  // SIGHUP rereads the tokens file.
  std::ofstream(Path("tokens.txt")) << "car-8 another-token\n";
  ::kill(oracle_.pid(), SIGHUP);
  EXPECT_TRUE(WaitForLog(oracle_log_, "tokens reloaded: 1 clients", 60s)) << Slurp(oracle_log_);
}

TEST_F(OracleE2E, FramesWaitForAnOracleThatStartsLateAndSurviveItDyingMidBatch) {
  const int port = FreePort();
  StartDaemon(WriteConfig(ImagesDir(200), port));
  // No oracle yet: frames are selected and wait.
  ASSERT_TRUE(WaitForLog(daemon_.log(), "frames stay pending", 60s)) << Slurp(daemon_.log());
  ASSERT_TRUE(Eventually([&] { return Count("1") >= 8; }, 60s));
  EXPECT_EQ(Count("state = 'labeled'"), 0);
  EXPECT_EQ(Count("state = 'failed'"), 0);
  StartOracle(port);
  // Once it labels, kill it in the middle of a later batch, then bring it back.
  ASSERT_TRUE(WaitForLog(oracle_log_, "infer 200", 60s)) << Slurp(oracle_log_);
  std::this_thread::sleep_for(300ms);
  KillOracle();
  std::this_thread::sleep_for(1500ms);
  EXPECT_EQ(Count("state = 'failed'"), 0);
  StartOracle(port);
  ASSERT_EQ(WaitDaemon(), 0) << Slurp(daemon_.log());
  CheckLabelsMatchTheDetector();
  EXPECT_NE(Slurp(daemon_.log()).find("oracle back after"), std::string::npos)
      << Slurp(daemon_.log());
}

TEST_F(OracleE2E, ADaemonKilledMidUploadLosesAndDuplicatesNothing) {
  const int port = FreePort();
  StartOracle(port);
  const std::string config = WriteConfig(ImagesDir(200), port);
  // Kill -9 while a batch is in flight (its frames are 'uploading' from the
  // claim until the labels commit; the oracle takes about a second per
  // batch of 4, so the kill lands inside it), restarting each time.
  for (int round = 0; round < 3; ++round) {
    StartDaemon(config);
    if (round > 0) {
      ASSERT_TRUE(WaitForLog(daemon_.log(), "were being uploaded when the daemon stopped", 60s))
          << Slurp(daemon_.log());
    }
    ASSERT_TRUE(WaitForLog(daemon_.log(), "uplink: batch of", 120s)) << Slurp(daemon_.log());
    ASSERT_TRUE(Eventually([&] { return Count("state = 'uploading'") > 0; }, 60s));
    KillDaemon();
    EXPECT_GT(Count("state = 'uploading'") + Count("state = 'labeled'"), 0);
  }
  StartDaemon(config);
  ASSERT_EQ(WaitDaemon(), 0) << Slurp(daemon_.log());
  CheckLabelsMatchTheDetector();
  EXPECT_EQ(Q("PRAGMA integrity_check"), "ok");
}

}  // namespace
