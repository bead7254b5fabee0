// The spool lifecycle end to end (docs/store-schema.md, "Lifecycle"), all
// real: framescoped at pace = "max" on a looping camera with a 4 MiB quota,
// framescope-oracle labelling over TLS, retrains asked for as labels come.
// Twenty quota-fills of frames go through: selection never stays paused,
// the spool never exceeds the quota, every frame left has its intact JPEG,
// and the retrains still find their validation and replay frames.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <optional>

#include "learning_loop.h"

namespace {

using namespace std::chrono_literals;
using framescope::testing::LearningLoop;
using framescope::testing::LoopConfig;
using framescope::testing::Slurp;
using Json = nlohmann::json;
namespace fs = std::filesystem;

constexpr std::int64_t kQuota = 4 << 20;

class SpoolLifecycle : public LearningLoop {
 protected:
  // 120 vtest frames at twice their size (about 370 kB as JPEG): four
  // times fewer frames per quota than at the camera's own, so twenty fills
  // take a few hundred frames of the oracle's time.
  std::string Images() {
    const std::string d = Path("images");
    fs::create_directories(d);
    cv::VideoCapture cap("/usr/share/doc/opencv-doc/examples/data/vtest.avi");
    cv::Mat f, big;
    char name[32];
    for (int i = 0; i < 120 && cap.read(f); ++i) {
      cv::resize(f, big, {}, 2, 2, cv::INTER_LINEAR);
      std::snprintf(name, sizeof name, "/%04d.jpg", i);
      cv::imwrite(d + name, big, {cv::IMWRITE_JPEG_QUALITY, 95});
    }
    return d;
  }
  Json Stats() { return Json::parse(Ctl("--json stats"), nullptr, false); }
};

TEST_F(SpoolLifecycle, TwentyQuotaFillsAndSelectionGoesOn) {
  LoopConfig c;
  c.source = "images:" + Images();
  c.at_end = framescope::config::AtEnd::kLoop;
  c.rate = 1.0;  // every frame: the test is about the spool, not the ranking
  // About 11 frames fill the quota. What is kept for learning may take a
  // quarter of it, so the open phase has room for the 5 new labels a
  // retrain wants: a quota that small still learns.
  c.min_new_labels = 5;
  c.steps = 20;
  c.learning = "max_train_frames = 20\n";
  c.store = "quota_bytes = \"4 MiB\"\njpeg_quality = 95\nretain_learning_share = 0.25\n";
  StartDaemon(WriteConfig(c));

  std::uint64_t through = 0, max_spool = 0, longest_pause_polls = 0, pause_polls = 0;
  int retrains_asked = 0;
  // Generous: 439 s beside stress-ng --cpu 2, 1315 s with more load still
  // (docs/testing.md, "Tests under load").
  const auto started = std::chrono::steady_clock::now();
  const auto deadline = started + 2400s;
  std::optional<std::chrono::steady_clock::duration> filled_at;
  while (std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(1s);
    ASSERT_NE(::waitpid(daemon_.pid(), nullptr, WNOHANG), daemon_.pid()) << Slurp(daemon_.log());
    const Json s = Stats();
    if (!s.is_object()) continue;  // not serving yet
    const std::uint64_t spool = s.value("spool_bytes", 0ull);
    max_spool = std::max(max_spool, spool);
    // What a reader of the spool directory sees, not only the counter.
    std::uint64_t on_disk = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(Path(store_ + "/spool"), ec))
      if (e.path().extension() == ".jpg") on_disk += e.file_size(ec);
    max_spool = std::max(max_spool, on_disk);
    through = spool + s.value("evicted_bytes", 0ull);
    if (!filled_at && through >= 20 * static_cast<std::uint64_t>(kQuota))
      filled_at = std::chrono::steady_clock::now() - started;
    // A pause ends once labels arrive and retention makes room: no poll
    // streak of it may last (the oracle labels several frames a second).
    const Json st = Json::parse(Ctl("--json status"), nullptr, false);
    const bool paused = st.is_object() && st["selection"].value("paused_spool_full", false);
    pause_polls = paused ? pause_polls + 1 : 0;
    longest_pause_polls = std::max(longest_pause_polls, pause_polls);
    // Twenty fills, and (the trainer runs at nice 19 and may be slower
    // than the stream) two retrains, the second with replay.
    if (through >= 20 * static_cast<std::uint64_t>(kQuota) &&
        Q("SELECT count(*) FROM models WHERE phase > 1 AND replay_frames > 0") != "0")
      break;
    if (std::chrono::steady_clock::now().time_since_epoch() / 1s % 10 == 0) {
      Ctl("retrain");  // ignored while one runs or too few new labels
      ++retrains_asked;
    }
  }
  const std::string log = Slurp(daemon_.log());
  ASSERT_GE(through, 20 * static_cast<std::uint64_t>(kQuota)) << log;
  EXPECT_LE(max_spool, static_cast<std::uint64_t>(kQuota)) << "the spool passed its quota";
  EXPECT_LT(longest_pause_polls, 120u) << "selection stayed paused for two minutes\n" << log;
  const Json final_stats = Stats();
  EXPECT_GT(final_stats.value("frames_evicted", 0ull), 0u);
  EXPECT_EQ(StopDaemon(), 0) << log;

  // Every frame left has its intact JPEG, and nothing else is in the spool.
  EXPECT_EQ(Q("PRAGMA integrity_check"), "ok");
  const int rows = std::stoi(Q("SELECT count(*) FROM frames"));
  int intact = 0;
  for (int offset = 0; offset < rows; ++offset) {
    const std::string row =
        Q("SELECT jpeg_path || ' ' || jpeg_bytes FROM frames ORDER BY id "
          "LIMIT 1 OFFSET " +
          std::to_string(offset));
    const std::string path = row.substr(0, row.find(' '));
    const std::string bytes = row.substr(row.find(' ') + 1);
    const std::string file = Path(store_ + "/" + path);
    ASSERT_TRUE(fs::exists(file)) << path;
    EXPECT_EQ(std::to_string(fs::file_size(file)), bytes) << path;
    intact += !cv::imread(file).empty();
  }
  EXPECT_EQ(intact, rows);
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(Path(store_ + "/spool")))
    files += e.path().extension() == ".jpg";
  EXPECT_EQ(files, static_cast<std::size_t>(rows)) << "a file without its row";

  // The learning loop went on: phases closed and were marked, and the last
  // retrain was judged on held-out frames and replayed earlier ones.
  const int phases = std::stoi(Q("SELECT count(*) FROM models WHERE phase > 0"));
  EXPECT_GE(phases, 2) << log;
  EXPECT_GE(std::stoi(Q("SELECT count(*) FROM phases")), 1);
  EXPECT_GT(std::stoi(Q("SELECT count(*) FROM frames WHERE keep = 'validation'")), 0);
  EXPECT_GT(std::stoi(Q("SELECT validation_frames FROM models ORDER BY version DESC LIMIT 1")), 0);
  EXPECT_GT(std::stoi(Q("SELECT max(replay_frames) FROM models")), 0) << log;
  std::fprintf(stderr,
               "spool lifecycle: %llu bytes through a %lld-byte quota (%.1f fills), %s frames "
               "evicted, spool peak %llu, %d phases, %d retrains asked, longest pause %llu s\n",
               static_cast<unsigned long long>(through), static_cast<long long>(kQuota),
               static_cast<double>(through) / kQuota, final_stats["frames_evicted"].dump().c_str(),
               static_cast<unsigned long long>(max_spool), phases, retrains_asked,
               static_cast<unsigned long long>(longest_pause_polls));
  std::fprintf(stderr, "spool lifecycle: twenty fills after %lld s, the test ended after %lld s\n",
               static_cast<long long>(filled_at ? *filled_at / 1s : -1),
               static_cast<long long>((std::chrono::steady_clock::now() - started) / 1s));
  // Each version's phase, replayed frames and age in seconds since the first.
  std::fprintf(stderr, "spool lifecycle: versions (phase/replay/s): %s\n",
               Q("SELECT group_concat(phase || '/' || replay_frames || '/' || "
                 "((created_at - (SELECT min(created_at) FROM models)) / 1000), ' ') FROM models")
                   .c_str());
}

}  // namespace
