// framescoped from the outside: a real process on real footage, real SQLite,
// signals and kill -9.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <random>
#include <sstream>
#include <thread>

#include "../support/process.h"
#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"
#include "../support/vtest_images.h"
#include "framescope/store/store.h"

namespace {

using framescope::testing::TempDir;

namespace fs = std::filesystem;
const std::string kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

std::string WriteConfig(const TempDir& dir, const std::string& extra) {
  std::string path = dir.path() + "/framescope.toml";
  // Its own control socket: tests run in parallel.
  std::ofstream(path) << "[store]\ndir = \"" << dir.path() << "/store\"\n"
                      << extra << "\n[control]\nsocket = \"" << dir.path() << "/control.sock\"\n";
  return path;
}

// Starts framescoped; stderr goes to `log`.
pid_t Spawn(const std::vector<std::string>& args, const std::string& log) {
  return framescope::testing::Spawn(
      FRAMESCOPED, args, log, {std::string("FRAMESCOPE_MODELS_DIR=") + FRAMESCOPE_MODELS_DIR});
}

using framescope::testing::RssKiB;
using framescope::testing::Slurp;
using framescope::testing::Wait;
using framescope::testing::WaitForLog;

std::string VtestImages(const TempDir& dir, int frames) {
  return framescope::testing::WriteVtestJpegs(dir.path() + "/images", frames);
}

std::string IntegrityCheck(const std::string& db_path) {
  return framescope::testing::QueryText(db_path, "PRAGMA integrity_check");
}

TEST(Framescoped, CheckConfigValidatesAndPrintsTheEffectiveConfig) {
  TempDir dir;
  std::string good = WriteConfig(dir, "[valuation]\nwindow = 7\n");
  std::string out_path = dir.path() + "/out.txt";
  // The check loads the models too (deployment_check.h): from the build's.
  const std::string models = std::string("FRAMESCOPE_MODELS_DIR=") + FRAMESCOPE_MODELS_DIR + " ";
  std::string cmd = models + FRAMESCOPED + " --check-config --config " + good + " > " + out_path;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << Slurp(out_path);
  std::string out = Slurp(out_path);
  EXPECT_NE(out.find("[valuation]\nwindow = 7\n"), std::string::npos) << out;
  EXPECT_NE(out.find("[store]\ndir = \"" + dir.path() + "/store\""), std::string::npos) << out;

  std::string bad = dir.path() + "/bad.toml";
  std::ofstream(bad) << "[valuation]\nwindow = 1\n";
  cmd = models + FRAMESCOPED + " --check-config --config " + bad + " 2> " + out_path;
  int rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  EXPECT_EQ(Slurp(out_path),
            "framescoped: " + bad +
                ":2: valuation.window = 1: must be an odd integer >= 3 (at most 63)\n");
}

TEST(Framescoped, SelectsTenPercentOfVtestDurablyAndAgreesWithEval) {
  TempDir dir;
  std::string cfg =
      WriteConfig(dir,
                  "[camera]\npace = \"max\"\nat_end = \"exit\"\n[selection]\npolicy = "
                  "\"block-topk\"\nrate = 0.10\n");
  std::string log = dir.path() + "/log.txt";
  ASSERT_EQ(Wait(Spawn({"--config", cfg}, log)), 0) << Slurp(log);
  auto store = framescope::store::Store::Open([&] {
    framescope::config::StoreConfig c;
    c.dir = dir.path() + "/store";
    return c;
  }());
  ASSERT_TRUE(store.ok()) << store.status().message();
  auto rows = (*store)->List();
  ASSERT_TRUE(rows.ok());
  ASSERT_GE(rows->size(), 79u);
  ASSERT_LE(rows->size(), 80u);
  std::map<std::uint64_t, double> stored;
  for (const auto& f : *rows) {
    EXPECT_EQ(f.state, framescope::store::FrameState::kPending);
    cv::Mat img = cv::imread(dir.path() + "/store/" + f.jpeg_path);
    EXPECT_EQ(img.size(), cv::Size(768, 576)) << f.jpeg_path << " does not decode";
    EXPECT_GT(f.record.tntk, 0);
    stored[f.record.seq] = f.record.value;
  }
  EXPECT_NE(Slurp(log).find("frames_skipped_overrun 0"), std::string::npos)
      << "pace = max waits, never skips";

  // The same file and config through framescope-eval: the same frames, the same values.
  std::string csv = dir.path() + "/eval.csv";
  std::string cmd = std::string("FRAMESCOPE_MODELS_DIR=") + FRAMESCOPE_MODELS_DIR + " " +
                    FRAMESCOPE_EVAL + " score --video " + kVtest + " --config " + cfg + " > " + csv;
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  std::size_t eval_selected = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> cell;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) cell.push_back(c);
    if (cell[7] != "1") continue;
    ++eval_selected;
    auto seq = std::stoull(cell[0]);
    ASSERT_TRUE(stored.count(seq)) << "eval selected " << seq << ", the daemon did not";
    EXPECT_NEAR(stored[seq], std::stod(cell[5]), 1e-8 * std::abs(stored[seq]));
  }
  EXPECT_EQ(eval_selected, stored.size());
  EXPECT_EQ(IntegrityCheck(dir.path() + "/store/framescope.db"), "ok");
}

TEST(Framescoped, SigtermStopsCleanlyAndARestartContinues) {
  TempDir dir;
  std::string cfg =
      WriteConfig(dir, "[camera]\npace = \"native\"\n[selection]\nblock_frames = 10\n");
  std::string log = dir.path() + "/log.txt";
  pid_t pid = Spawn({"--config", cfg}, log);
  // Stop while frames flow: after the first durable selection.
  ASSERT_TRUE(WaitForLog(log, "selected seq", std::chrono::seconds(180))) << Slurp(log);
  auto t0 = std::chrono::steady_clock::now();
  ::kill(pid, SIGTERM);
  EXPECT_EQ(Wait(pid), 0) << Slurp(log);
  // The unit gives a stop TimeoutStopSec=90s; the drain (at most the rings'
  // frames) must end well inside it, however busy the machine.
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(45))
      << "drain took too long";
  std::string text = Slurp(log);
  EXPECT_NE(text.find("stopping the camera, draining"), std::string::npos) << text;
  // Every captured frame is accounted for: scored, or counted as skipped
  // (at native pace a busy machine may skip; that is the design, so the
  // count, not its being zero, is what is checked).
  const auto counter = [&](const std::string& name) {
    const std::size_t at = text.find("<6>" + name + " ");
    return at == std::string::npos ? -1 : std::stoll(text.substr(at + name.size() + 4));
  };
  ASSERT_GT(counter("frames_captured"), 0) << text;
  EXPECT_EQ(counter("frames_captured"),
            counter("frames_scored") + counter("frames_skipped_overrun") +
                counter("frames_skipped_score_every") + counter("frames_unvalued_at_stop"))
      << text;
  EXPECT_NE(text.find("<5>stopped"), std::string::npos) << text;
  // The restart opens the same store without repairs.
  pid = Spawn({"--config", cfg}, log + "2");
  ASSERT_TRUE(WaitForLog(log + "2", "started:", std::chrono::seconds(180))) << Slurp(log + "2");
  ::kill(pid, SIGINT);
  EXPECT_EQ(Wait(pid), 0);
  EXPECT_EQ(Slurp(log + "2").find("store: "), std::string::npos) << "repairs after a clean stop";
  EXPECT_EQ(IntegrityCheck(dir.path() + "/store/framescope.db"), "ok");
}

// kill -9 at random moments of a run, 20 times: no row without its file, no
// file without its row after reconciliation, no truncated JPEG, a database
// that passes integrity_check, and every restart continues. Each kill lands
// a random time after the round's first stored frame, not after a fixed
// time, so a slow or busy machine still kills while frames are being
// stored (a fixed 0.8-2.5 s once stored only 18 frames in 20 rounds).
TEST(Framescoped, KillNineAtRandomMomentsLosesAndCorruptsNothing) {
  TempDir dir;
  std::string cfg =
      WriteConfig(dir,
                  "[camera]\npace = \"max\"\nat_end = \"loop\"\n[selection]\nblock_frames = 10\n"
                  "rate = 0.3\n");
  std::mt19937 rng(7);
  std::size_t before = 0;
  for (int round = 0; round < 20; ++round) {
    std::string log = dir.path() + "/log" + std::to_string(round);
    pid_t pid = Spawn({"--config", cfg}, log);
    // "selected seq" is logged once the frame is durable (pipeline.cpp).
    ASSERT_TRUE(WaitForLog(log, "selected seq", std::chrono::seconds(180)))
        << "round " << round << ": nothing stored\n"
        << Slurp(log);
    std::this_thread::sleep_for(
        std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 1500)(rng)));
    ::kill(pid, SIGKILL);
    ASSERT_EQ(Wait(pid), 128 + SIGKILL) << Slurp(log);

    framescope::config::StoreConfig sc;
    sc.dir = dir.path() + "/store";
    auto store = framescope::store::Store::Open(sc);
    ASSERT_TRUE(store.ok()) << store.status().message();
    const auto& rep = (*store)->reconcile_report();
    EXPECT_EQ(rep.rows_without_file, 0u) << "round " << round;
    EXPECT_EQ(rep.files_quarantined, 0u) << "round " << round;
    auto rows = (*store)->List();
    ASSERT_TRUE(rows.ok());
    for (const auto& f : *rows) {
      std::string path = dir.path() + "/store/" + f.jpeg_path;
      ASSERT_EQ(static_cast<std::int64_t>(fs::file_size(path)), f.jpeg_bytes) << path;
      ASSERT_FALSE(cv::imread(path).empty()) << "does not decode: " << path;
    }
    std::size_t files = 0;
    for (const auto& e : fs::directory_iterator(dir.path() + "/store/spool"))
      files += e.is_regular_file();
    EXPECT_EQ(files, rows->size()) << "round " << round;
    EXPECT_EQ(IntegrityCheck(dir.path() + "/store/framescope.db"), "ok") << "round " << round;
    EXPECT_GE(rows->size(), before) << "rows lost";
    before = rows->size();
  }
  // At least one frame stored in every round, so every kill landed while
  // the daemon was storing.
  EXPECT_GE(before, 20u) << "the kills must land while frames are being stored";
}

// learning.head = "centernet-head": the pretrained CenterNet head (in the
// models directory) is imported as version 1 and runs in the valuation
// thread on the same backbone pass, its stride-4 map computed on the frames
// it runs on (every 4th here). vtest.avi is a crowd: it finds people.
TEST(Framescoped, ThePretrainedHeadIsTheFirstModelAndFindsPeople) {
  TempDir dir;
  const std::string images = VtestImages(dir, 40);
  std::string cfg = WriteConfig(dir, "[camera]\nsource = \"images:" + images +
                                         "\"\npace = \"max\"\nat_end = \"exit\"\n[learning]\n"
                                         "head = \"centernet-head\"\ndetect_every = 4\n");
  std::string log = dir.path() + "/log.txt";
  ASSERT_EQ(Wait(Spawn({"--config", cfg}, log)), 0) << Slurp(log);
  const std::string text = Slurp(log);
  EXPECT_NE(text.find("the initial head from learning.head = centernet-head"), std::string::npos)
      << text;
  const auto counter = [&](const std::string& name) {
    const std::size_t at = text.find("<6>" + name + " ");
    return at == std::string::npos ? -1 : std::stoll(text.substr(at + name.size() + 4));
  };
  EXPECT_EQ(counter("detector_model_version"), 1) << text;
  EXPECT_GE(counter("frames_detected"), 9) << text;  // 40 frames, every 4th
  EXPECT_LE(counter("frames_detected"), 10) << text;
  // The oracle finds about 7 people a frame in vtest at 512 x 512.
  EXPECT_GE(counter("objects_detected"), 2 * counter("frames_detected")) << text;
}

// valuation.kernel = "head-gradient": the kernel's feature is the pretrained
// head's loss gradient at its own detections, computed on every frame (the
// head runs on each), while the event and density count still runs every
// detect_every-th. No frame is left without a feature, and the block takes
// its 10%.
TEST(Framescoped, TheHeadGradientKernelValuesEveryFrameWithTheHead) {
  TempDir dir;
  const std::string images = VtestImages(dir, 60);
  std::string cfg = WriteConfig(
      dir, "[camera]\nsource = \"images:" + images +
               "\"\npace = \"max\"\nat_end = \"exit\"\n[valuation]\nkernel = \"head-gradient\"\n"
               "[learning]\nhead = \"centernet-head\"\ndetect_every = 4\n");
  std::string log = dir.path() + "/log.txt";
  ASSERT_EQ(Wait(Spawn({"--config", cfg}, log)), 0) << Slurp(log);
  const std::string text = Slurp(log);
  const auto counter = [&](const std::string& name) {
    const std::size_t at = text.find("<6>" + name + " ");
    return at == std::string::npos ? -1 : std::stoll(text.substr(at + name.size() + 4));
  };
  EXPECT_EQ(counter("frames_scored"), 60) << text;
  EXPECT_EQ(counter("frames_degenerate"), 0) << text;
  EXPECT_EQ(counter("frames_selected"), 6) << text;  // ceil(0.1 * 60) in the one short block
  EXPECT_EQ(counter("frames_detected"), 15) << text;
  EXPECT_EQ(text.find("head-gradient"), std::string::npos) << "no warning expected:\n" << text;
}

TEST(Framescoped, StartupErrorsAreClearAndNonZero) {
  TempDir dir;
  std::ofstream(dir.path() + "/store") << "a file where the store directory should be";
  std::string cfg = WriteConfig(dir, "");
  std::string log = dir.path() + "/log.txt";
  EXPECT_EQ(Wait(Spawn({"--config", cfg}, log)), 1);
  EXPECT_NE(Slurp(log).find("store.dir = \"" + dir.path() + "/store\": cannot"), std::string::npos)
      << Slurp(log);

  TempDir dir2;
  fs::create_directories(dir2.path() + "/store");
  std::ofstream(dir2.path() + "/store/framescope.db")
      << "not a database, not at all, just text in a file";
  cfg = WriteConfig(dir2, "");
  EXPECT_EQ(Wait(Spawn({"--config", cfg}, log)), 1);
  EXPECT_NE(Slurp(log).find("is not a SQLite database"), std::string::npos) << Slurp(log);

  // Unwritable: a read-only filesystem (root ignores permission bits, not this).
  TempDir dir3;
  const std::string ro = dir3.path() + "/store";
  fs::create_directories(ro);
  ASSERT_EQ(std::system(("mount -t tmpfs -o ro,size=1m framescope-ro " + ro).c_str()), 0)
      << "this test mounts a tmpfs: run the tests as root (tools/dev test does)";
  cfg = WriteConfig(dir3, "");
  EXPECT_EQ(Wait(Spawn({"--config", cfg}, log)), 1);
  EXPECT_NE(Slurp(log).find("store.dir = \"" + ro + "\": not writable: Read-only file system"),
            std::string::npos)
      << Slurp(log);
  std::system(("umount " + ro).c_str());
}

}  // namespace

namespace {

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto pos = text.find(what); pos != std::string::npos; pos = text.find(what, pos + 1)) ++n;
  return n;
}

std::size_t RowsIn(const std::string& store_dir) {
  framescope::config::StoreConfig sc;
  sc.dir = store_dir;
  sc.quota_bytes = 1 << 20;
  auto store = framescope::store::Store::Open(sc);
  EXPECT_TRUE(store.ok()) << store.status().message();
  return store.ok() ? (*store)->List()->size() : 0;
}

TEST(Framescoped, QuotaPausesSelectionOnceAndKeepsWhatWasStored) {
  TempDir dir;
  std::string cfg = WriteConfig(dir,
                                "quota_bytes = 1048576\n[camera]\npace = \"max\"\n[selection]\n"
                                "block_frames = 10\nrate = 0.2\n");
  std::string log = dir.path() + "/log.txt";
  ASSERT_EQ(Wait(Spawn({"--config", cfg}, log)), 0) << Slurp(log);
  std::string text = Slurp(log);
  EXPECT_EQ(Count(text, "selection paused: store.quota_bytes = 1048576 reached"), 1u) << text;
  EXPECT_EQ(text.find("frames_lost_to_pause 0\n"), std::string::npos)
      << "frames were selected while paused";
  std::size_t rows = RowsIn(dir.path() + "/store");
  EXPECT_GE(rows, 5u);  // about 110 kB a frame under 1 MiB
  EXPECT_LE(rows, 10u);
  std::uintmax_t bytes = 0;
  for (const auto& e : fs::directory_iterator(dir.path() + "/store/spool")) bytes += e.file_size();
  EXPECT_LE(bytes, 1u << 20);
}

// A tmpfs of `size` at `path` for the full-disk tests (they run as root).
bool MountTmpfs(const std::string& path, const std::string& size) {
  fs::create_directories(path);
  const bool ok =
      std::system(("mount -t tmpfs -o size=" + size + " framescope-test " + path).c_str()) == 0;
  EXPECT_TRUE(ok) << "this test mounts a tmpfs: run the tests as root (tools/dev test does)";
  return ok;
}

// A camera that never ends and a reserve that a small tmpfs can hold.
constexpr const char* kFullDiskConfig =
    "reserve_bytes = \"1 MiB\"\n[camera]\npace = \"native\"\nfps = 40\nat_end = \"loop\"\n"
    "[selection]\nblock_frames = 10\nrate = 0.3\n";

// A filesystem that really fills up (a 6 MiB tmpfs, as root): selection
// pauses with the reason logged once, the disk reserve goes to the
// database, nothing stored is lost, and when space returns (the tmpfs
// grows) the reserve is held again and selection resumes by itself.
TEST(Framescoped, FullDiskPausesAndResumesWhenSpaceReturns) {
  TempDir dir;
  const std::string store_dir = dir.path() + "/store";
  ASSERT_TRUE(MountTmpfs(store_dir, "6m"));
  std::string cfg = WriteConfig(dir, kFullDiskConfig);
  std::string log = dir.path() + "/log.txt";
  pid_t pid = Spawn({"--config", cfg}, log);
  // Waits are generous: filling 6 MiB takes about 170 scored frames, which
  // a busy machine under ASan scores at a few a second.
  EXPECT_TRUE(WaitForLog(log, "selection paused", std::chrono::seconds(600))) << Slurp(log);
  // Whichever write meets the full disk first: a JPEG (ENOSPC), or the row
  // after it, which is then recorded in the reserve's room ("met a full
  // disk"); which one depends on how many frames fit, so on the pace the
  // machine kept. Either way no JPEG is left without its row.
  const std::string when_full = Slurp(log);
  EXPECT_TRUE(when_full.find("No space left on device") != std::string::npos ||
              when_full.find("database or disk is full") != std::string::npos ||
              when_full.find("met a full disk") != std::string::npos)
      << when_full;
  EXPECT_NE(when_full.find("the disk under store.dir is full"), std::string::npos) << when_full;
  EXPECT_FALSE(fs::exists(store_dir + "/reserve")) << "the reserve goes to the database";
  // Counted read-only: opening the store would reconcile, which writes.
  auto rows_in = [&] {
    return static_cast<std::size_t>(std::stoul(framescope::testing::QueryText(
        store_dir + "/framescope.db", "SELECT count(*) FROM frames")));
  };
  std::size_t rows_when_full = rows_in();
  EXPECT_GT(rows_when_full, 5u);
  ASSERT_EQ(std::system(("mount -o remount,size=96m " + store_dir).c_str()), 0);
  EXPECT_TRUE(WaitForLog(log, "selection resumed", std::chrono::seconds(120))) << Slurp(log);
  EXPECT_EQ(fs::file_size(store_dir + "/reserve"), 1u << 20) << "held again first";
  // A frame stored after the resume (waited for, not slept on).
  EXPECT_TRUE(framescope::testing::Eventually([&] { return rows_in() > rows_when_full; },
                                              std::chrono::seconds(300)));
  ::kill(pid, SIGTERM);
  EXPECT_EQ(Wait(pid), 0) << Slurp(log);
  std::string text = Slurp(log);
  EXPECT_EQ(Count(text, "selection paused"), 1u) << "logged once per episode";
  EXPECT_GT(rows_in(), rows_when_full) << "selection resumed";
  EXPECT_EQ(RowsIn(store_dir), rows_in()) << "the store opens and reconciles to the same rows";
  EXPECT_EQ(IntegrityCheck(store_dir + "/framescope.db"), "ok");
  std::system(("umount " + store_dir).c_str());
}

// A start on a filesystem that is full to the last byte, with a crash's
// leftovers to reconcile and the disk reserve used up by an earlier
// episode: the daemon starts, says the disk is full, and runs with
// selection paused; nothing stored is lost. Freeing space reconciles, holds
// the reserve again and resumes selection, without a restart.
TEST(Framescoped, StartsOnAFullDiskPausedAndResumesWhenSpaceReturns) {
  TempDir dir;
  const std::string store_dir = dir.path() + "/store";
  ASSERT_TRUE(MountTmpfs(store_dir, "8m"));
  std::string cfg = WriteConfig(dir, kFullDiskConfig);
  const std::string db_path = store_dir + "/framescope.db";
  // -1 until the daemon has written its schema: the first poll can find
  // the database file before its tables (a busy machine, 2026-12-24).
  auto count = [&](const std::string& where) {
    return framescope::testing::QueryCount(db_path,
                                           ("SELECT count(*) FROM frames WHERE " + where).c_str());
  };
  std::string log = dir.path() + "/log-1.txt";
  pid_t pid = Spawn({"--config", cfg}, log);
  EXPECT_TRUE(
      framescope::testing::Eventually([&] { return count("1") >= 5; }, std::chrono::seconds(600)))
      << Slurp(log);
  ::kill(pid, SIGTERM);
  ASSERT_EQ(Wait(pid), 0) << Slurp(log);
  EXPECT_EQ(fs::file_size(store_dir + "/reserve"), 1u << 20) << "the reserve is held";

  // A crash's leftovers: three frames 'uploading', which reconciling must
  // write back to 'pending'. This connection, the last to close, keeps the
  // WAL and its index as the daemon's own does (store.cpp).
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(db_path.c_str(), &db), SQLITE_OK);
  int persist = 1;
  sqlite3_file_control(db, "main", SQLITE_FCNTL_PERSIST_WAL, &persist);
  ASSERT_EQ(sqlite3_exec(db,
                         "UPDATE frames SET state = 'uploading' WHERE id IN "
                         "(SELECT id FROM frames ORDER BY id LIMIT 3)",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  std::int64_t rows = 0;
  sqlite3_exec(
      db, "SELECT count(*) FROM frames",
      [](void* out, int, char** v, char**) {
        *static_cast<std::int64_t*>(out) = std::stoll(v[0]);
        return 0;
      },
      &rows, nullptr);
  sqlite3_close(db);
  ASSERT_GE(rows, 5);
  // The reserve used up earlier, and the rest of the disk taken by other
  // files, to the last block.
  fs::remove(store_dir + "/reserve");
  for (const char* bs : {"64k", "4k"})
    std::system(("dd if=/dev/zero bs=" + std::string(bs) + " of=" + store_dir + "/filler-" + bs +
                 " 2>/dev/null")
                    .c_str());

  log = dir.path() + "/log-2.txt";
  pid = Spawn({"--config", cfg}, log);
  EXPECT_TRUE(WaitForLog(log, "selection paused: the disk under store.dir is full",
                         std::chrono::seconds(300)))
      << Slurp(log);
  EXPECT_NE(Slurp(log).find("reconciling waits for space"), std::string::npos) << Slurp(log);
  ASSERT_NE(::waitpid(pid, nullptr, WNOHANG), pid) << "the daemon runs\n" << Slurp(log);
  EXPECT_EQ(count("1"), rows) << "nothing stored is lost";
  EXPECT_EQ(count("state = 'uploading'"), 3) << "not reconciled while the disk is full";

  fs::remove(store_dir + "/filler-64k");
  fs::remove(store_dir + "/filler-4k");
  EXPECT_TRUE(WaitForLog(log, "pending again", std::chrono::seconds(120))) << Slurp(log);
  EXPECT_TRUE(WaitForLog(log, "selection resumed", std::chrono::seconds(120))) << Slurp(log);
  EXPECT_TRUE(
      framescope::testing::Eventually([&] { return count("1") > rows; }, std::chrono::seconds(300)))
      << "a frame stored after the resume\n"
      << Slurp(log);
  ::kill(pid, SIGTERM);
  EXPECT_EQ(Wait(pid), 0) << Slurp(log);
  EXPECT_EQ(count("state = 'uploading'"), 0);
  EXPECT_TRUE(fs::exists(store_dir + "/reserve")) << "held again before selection resumed";
  EXPECT_EQ(IntegrityCheck(db_path), "ok");
  EXPECT_EQ(RowsIn(store_dir), count("1")) << "the store opens and reconciles to the same rows";
  std::system(("umount " + store_dir).c_str());
}

// valuation.mmd.reference = "first" (release 1's): saved, reused. A rolling
// reference is not saved (RollingIsTheLastFramesRebuiltEveryRefresh).
TEST(Framescoped, TheFrozenReservoirIsSavedAndReusedAfterARestart) {
  TempDir dir;
  std::string cfg = WriteConfig(dir,
                                "[camera]\npace = \"max\"\n[valuation.mmd]\nreservoir = 50\n"
                                "reference = \"first\"\n[selection]\nblock_frames = 10\n");
  std::string log = dir.path() + "/log.txt";
  ASSERT_EQ(Wait(Spawn({"--config", cfg}, log)), 0) << Slurp(log);
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir.path() + "/store/framescope.db").c_str(), &db), SQLITE_OK);
  auto scalar = [&](const char* sql) {
    sqlite3_stmt* st = nullptr;
    double v = -1;
    if (sqlite3_prepare_v2(db, sql, -1, &st, nullptr) == SQLITE_OK &&
        sqlite3_step(st) == SQLITE_ROW)
      v = sqlite3_column_double(st, 0);
    sqlite3_finalize(st);
    return v;
  };
  EXPECT_EQ(scalar("SELECT rows FROM reference"), 50);
  EXPECT_EQ(scalar("SELECT dim FROM reference"), 528);
  // First run: the first 50 frames had no reference yet (mmd 0).
  EXPECT_GT(scalar("SELECT count(*) FROM frames WHERE seq < 50 AND mmd = 0"), 0);
  ASSERT_EQ(Wait(Spawn({"--config", cfg}, log)), 0) << Slurp(log);
  // Second run: the saved reference is there from the first frame on.
  EXPECT_EQ(
      scalar("SELECT count(*) FROM frames WHERE id > (SELECT max(id) / 2 FROM frames) AND mmd = 0"),
      0);
  sqlite3_close(db);
}

}  // namespace

namespace {

// Fixed memory: RSS stops growing once the daemon has warmed up while it
// loops over vtest.avi at pace = "max". This is the CI-length run of the
// 30-minute soak recorded in the README (tools/soak-rss): a warm-up of at
// least 15 s and 30 selected frames (past the MMD reservoir's 256 frames,
// however slow the machine), then two measured stretches of at least 30 s
// and one pass over the file each. The second may not grow by 2 MiB over
// the first's peak: a leak grows in both, while caches that fill to their
// bound (SQLite's page cache, 2 MB a connection by default) and the
// allocator's own slack settle in the first. (A single stretch against the
// warm-up's RSS, bounded at 2 MiB, failed once on a busy machine at
// 2072 KiB.) ASan's quarantine would hold freed memory on purpose, so this
// child runs without it.
TEST(Framescoped, RssStaysFlatWhileLoopingAtMaxPace) {
  TempDir dir;
  std::string cfg = WriteConfig(dir, "[camera]\npace = \"max\"\nat_end = \"loop\"\n");
  std::string log = dir.path() + "/log.txt";
  ::setenv("ASAN_OPTIONS", "detect_leaks=0:quarantine_size_mb=0:thread_local_quarantine_size_kb=0",
           1);
  pid_t pid = Spawn({"--config", cfg}, log);
  ::unsetenv("ASAN_OPTIONS");
  auto selected = [&] {
    const std::string t = Slurp(log);
    std::size_t n = 0;
    for (auto p = t.find("selected seq"); p != std::string::npos; p = t.find("selected seq", p + 1))
      ++n;
    return n;
  };
  std::this_thread::sleep_for(std::chrono::seconds(15));
  ASSERT_TRUE(
      framescope::testing::Eventually([&] { return selected() >= 30; }, std::chrono::seconds(300)))
      << Slurp(log);
  const long base = RssKiB(pid);
  // The peak RSS over 30 s and one pass over the file (80 of its 795 frames
  // are selected per pass), up to 400 s.
  auto stretch_peak = [&] {
    const std::size_t at_start = selected();
    long peak = RssKiB(pid);
    for (int i = 0; i < 400 && (i < 30 || selected() <= at_start + 85); ++i) {
      std::this_thread::sleep_for(std::chrono::seconds(1));
      peak = std::max(peak, RssKiB(pid));
    }
    return peak;
  };
  const long first = stretch_peak();
  const long second = stretch_peak();
  std::printf("RSS %ld KiB after warm-up, peak %ld KiB over one pass, %ld KiB over the next\n",
              base, first, second);
  ::kill(pid, SIGTERM);
  EXPECT_EQ(Wait(pid), 0) << Slurp(log);
  ASSERT_GT(base, 0);
  EXPECT_LT(second - first, 2048) << "RSS " << base << " KiB after warm-up, peak " << first
                                  << " KiB over one pass, " << second << " KiB over the next";
  std::string text = Slurp(log);
  auto pos = text.find("frames_scored ");
  ASSERT_NE(pos, std::string::npos) << text;
  EXPECT_GT(std::stol(text.substr(pos + 14)), 795) << "the run must loop over the file";
}

}  // namespace
