// framescoped as a systemd service, from the outside: the exact sd_notify
// sequence on a datagram socket the test owns (as systemd would), the
// watchdog withheld for a hung thread, reload good and bad, and the control
// socket through framescopectl, including garbage.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "../support/net.h"
#include "../support/process.h"
#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"

namespace {

using namespace std::chrono_literals;
using framescope::testing::Eventually;
using framescope::testing::QueryText;
using framescope::testing::RssKiB;
using framescope::testing::Slurp;
using framescope::testing::TempDir;
using framescope::testing::Wait;
using framescope::testing::WaitForLog;
using Clock = std::chrono::steady_clock;

using framescope::testing::kModelsEnv;

// The service manager's end of $NOTIFY_SOCKET: every datagram, timestamped.
class NotifySocket {
 public:
  explicit NotifySocket(const std::string& path) : path_(path) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    timeval tv{0, 100000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    thread_ = std::thread([this] {
      char buf[4096];
      while (!stop_) {
        ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
        if (n <= 0) continue;
        std::lock_guard lock(mu_);
        messages_.push_back({Clock::now(), std::string(buf, static_cast<std::size_t>(n))});
        if (on_message_) on_message_(messages_.back().text);
      }
    });
  }
  ~NotifySocket() {
    stop_ = true;
    thread_.join();
    ::close(fd_);
  }
  struct Message {
    Clock::time_point at;
    std::string text;
  };
  std::vector<Message> messages() {
    std::lock_guard lock(mu_);
    return messages_;
  }
  int Count(const std::string& text) {
    int n = 0;
    for (const auto& m : messages()) n += m.text == text;
    return n;
  }
  int Index(const std::string& prefix, int from = 0) {
    auto m = messages();
    for (int i = from; i < static_cast<int>(m.size()); ++i)
      if (m[static_cast<std::size_t>(i)].text.rfind(prefix, 0) == 0) return i;
    return -1;
  }
  void OnMessage(std::function<void(const std::string&)> f) {
    std::lock_guard lock(mu_);
    on_message_ = std::move(f);
  }
  std::string env() const { return "NOTIFY_SOCKET=" + path_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex mu_;
  std::vector<Message> messages_;
  std::function<void(const std::string&)> on_message_;
};

class Service : public ::testing::Test {
 protected:
  std::string Config(const std::string& extra) {
    const std::string path = dir_.path() + "/framescope.toml";
    std::ofstream(path) << extra << "\n[store]\ndir = \"" << dir_.path()
                        << "/store\"\n[control]\nsocket = \"" << Socket() << "\"\n";
    return path;
  }
  std::string Socket() const { return dir_.path() + "/control.sock"; }
  std::string Log() const { return dir_.path() + "/log.txt"; }
  pid_t Start(const std::string& config, std::vector<std::string> env = {}) {
    env.push_back(kModelsEnv);
    pid_ = framescope::testing::Spawn(FRAMESCOPED, {"--config", config}, Log(), env);
    return pid_;
  }
  void TearDown() override {
    if (pid_ > 0 && ::kill(pid_, 0) == 0) {
      ::kill(pid_, SIGKILL);
      Wait(pid_);
    }
  }
  // framescopectl ARGS...; its exit code, stdout in `out`.
  int Ctl(const std::string& args, std::string* out = nullptr) {
    const std::string file = dir_.path() + "/ctl.out";
    int rc = std::system(
        (std::string(FRAMESCOPECTL) + " --socket " + Socket() + " " + args + " >" + file + " 2>&1")
            .c_str());
    if (out) *out = Slurp(file);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  }
  nlohmann::json CtlJson(const std::string& args) {
    std::string out;
    EXPECT_EQ(Ctl(args + " --json", &out), 0) << out;
    auto j = nlohmann::json::parse(out, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << out;
    return j;
  }

  TempDir dir_{"framescope-svc"};
  pid_t pid_ = -1;
};

std::uint64_t MonotonicUsec() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000u +
         static_cast<std::uint64_t>(ts.tv_nsec) / 1000u;
}

TEST_F(Service, NotifiesReadyStatusWatchdogReloadingAndStoppingInOrder) {
  NotifySocket notify(dir_.path() + "/notify.sock");
  bool socket_existed_at_ready = false;
  notify.OnMessage([&](const std::string& m) {
    struct stat st;
    if (m == "READY=1" && !socket_existed_at_ready)
      socket_existed_at_ready = ::stat(Socket().c_str(), &st) == 0 && S_ISSOCK(st.st_mode);
  });
  const std::string cfg = Config("[camera]\npace = \"native\"\nat_end = \"loop\"\n");
  Start(cfg, {notify.env(), "WATCHDOG_USEC=1000000"});
  ASSERT_TRUE(Eventually([&] { return notify.Index("READY=1") >= 0; }, 30s)) << Slurp(Log());
  EXPECT_EQ(notify.Index("READY=1"), 0) << "READY=1 comes first";
  EXPECT_TRUE(socket_existed_at_ready) << "READY=1 before the control socket existed";
  // STATUS= kept current; WATCHDOG=1 every half WatchdogSec (500 ms): at
  // least 5 pings come (waited for, so a busy machine's late threads only
  // make it slower), and never more than one per 500 ms since READY=1.
  const auto ready = std::chrono::steady_clock::now();
  int statuses = 0, pings = 0;
  const auto count = [&] {
    statuses = pings = 0;
    for (const auto& m : notify.messages()) {
      statuses += m.text.rfind("STATUS=", 0) == 0;
      pings += m.text == "WATCHDOG=1";
    }
    return statuses >= 2 && pings >= 5;
  };
  EXPECT_TRUE(Eventually(count, 120s)) << statuses << " STATUS=, " << pings << " WATCHDOG=1";
  const double since_ready_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - ready).count();
  EXPECT_LE(pings, 2 * since_ready_s + 3) << "pings more often than every 500 ms";
  auto msgs = notify.messages();
  const int status = notify.Index("STATUS=");
  ASSERT_GE(status, 0);
  EXPECT_NE(msgs[static_cast<std::size_t>(status)].text.find(" fps, scored "), std::string::npos)
      << msgs[static_cast<std::size_t>(status)].text;
  EXPECT_NE(msgs[static_cast<std::size_t>(status)].text.find("uplink off"), std::string::npos);

  // SIGHUP: RELOADING=1 with MONOTONIC_USEC, then READY=1.
  const std::size_t before = notify.messages().size();
  const std::uint64_t t0 = MonotonicUsec();
  ::kill(pid_, SIGHUP);
  ASSERT_TRUE(
      Eventually([&] { return notify.Index("RELOADING=1", static_cast<int>(before)) >= 0; }, 10s));
  const int reloading = notify.Index("RELOADING=1", static_cast<int>(before));
  const std::string r = notify.messages()[static_cast<std::size_t>(reloading)].text;
  ASSERT_EQ(r.rfind("RELOADING=1\nMONOTONIC_USEC=", 0), 0u) << r;
  const std::uint64_t usec = std::stoull(r.substr(r.find('=', 12) + 1));
  EXPECT_GE(usec, t0);
  EXPECT_LE(usec, MonotonicUsec());
  ASSERT_TRUE(Eventually([&] { return notify.Index("READY=1", reloading) > reloading; }, 10s));

  // SIGTERM: STOPPING=1, then a clean exit.
  ::kill(pid_, SIGTERM);
  EXPECT_EQ(Wait(pid_), 0) << Slurp(Log());
  pid_ = -1;
  EXPECT_GE(notify.Index("STOPPING=1", reloading), 0);
}

TEST_F(Service, AHungThreadStopsTheWatchdogPings) {
  NotifySocket notify(dir_.path() + "/notify.sock");
  const std::string cfg = Config("[camera]\npace = \"native\"\nat_end = \"loop\"\n");
  Start(cfg, {notify.env(), "WATCHDOG_USEC=1000000", "FRAMESCOPE_TEST_HANG=valuation"});
  ASSERT_TRUE(WaitForLog(Log(), "withholding WATCHDOG=1", 40s)) << Slurp(Log());
  EXPECT_NE(Slurp(Log()).find("the valuation thread has not reported"), std::string::npos);
  const int pings = notify.Count("WATCHDOG=1");
  EXPECT_GE(pings, 4) << "pings while every thread was alive";
  std::this_thread::sleep_for(2500ms);
  EXPECT_EQ(notify.Count("WATCHDOG=1"), pings) << "no ping while a thread is stuck";
}

// A reload flood on the control socket (issue 21: no WATCHDOG=1 for 46 s
// once): seven clients each send bursts of 40 reloads for 30 s. The control
// thread serves one request per client per turn and beats after each, so
// the watchdog keeps pinging, and an eighth, well-behaved client (the
// operator's framescopectl) is still answered.
TEST_F(Service, AReloadFloodStarvesNeitherTheWatchdogNorOtherClients) {
  NotifySocket notify(dir_.path() + "/notify.sock");
  const std::string cfg = Config("[camera]\npace = \"native\"\nat_end = \"loop\"\n");
  Start(cfg, {notify.env(), "WATCHDOG_USEC=2000000"});
  ASSERT_TRUE(Eventually([&] { return Ctl("status") == 0; }, 60s)) << Slurp(Log());
  ASSERT_TRUE(Eventually([&] { return notify.Count("WATCHDOG=1") >= 2; }, 60s)) << Slurp(Log());
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, Socket().c_str(), sizeof a.sun_path - 1);
  std::string burst;
  for (int k = 0; k < 40; ++k) burst += "{\"v\":1,\"cmd\":\"reload\"}\n";
  std::atomic<int> answers{0};
  const auto flood_start = Clock::now();
  const auto flood_end = flood_start + 30s;
  std::vector<std::thread> flood;
  for (int t = 0; t < 7; ++t)
    flood.emplace_back([&] {
      while (Clock::now() < flood_end) {
        const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
          ::close(fd);
          std::this_thread::sleep_for(50ms);
          continue;
        }
        (void)!::send(fd, burst.data(), burst.size(), MSG_NOSIGNAL);
        timeval tv{1, 0};
        ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        char buf[4096];
        while (Clock::now() < flood_end) {
          const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
          if (n == 0) break;
          if (n < 0) continue;  // the 1 s receive timeout: look at the clock again
          answers += static_cast<int>(std::count(buf, buf + n, '\n'));
        }
        ::close(fd);
      }
    });
  // Meanwhile the operator asks, and is answered (framescopectl waits 25 s).
  std::this_thread::sleep_for(5s);
  const auto asked = Clock::now();
  std::string out;
  EXPECT_EQ(Ctl("status", &out), 0) << out;
  const double waited_s = std::chrono::duration<double>(Clock::now() - asked).count();
  for (auto& t : flood) t.join();
  // (Its own bound is 25 s; the old loop let it time out. How long it
  // waited depends on the machine, so it is only reported.)
  std::printf("framescopectl status during the flood: answered in %.1f s\n", waited_s);
  EXPECT_GT(answers.load(), 20) << "the flood's reloads were served";
  // The pings went on through the flood: never a gap the watchdog would
  // have called a hung thread (the control thread's deadline is 10 s).
  std::vector<Clock::time_point> pings;
  for (const auto& m : notify.messages())
    if (m.text == "WATCHDOG=1" && m.at >= flood_start - 2s) pings.push_back(m.at);
  ASSERT_GE(pings.size(), 2u);
  double widest_gap_s = 0;
  for (std::size_t i = 1; i < pings.size(); ++i)
    widest_gap_s =
        std::max(widest_gap_s, std::chrono::duration<double>(pings[i] - pings[i - 1]).count());
  // The control thread's deadline is 10 s: a gap near it means it was
  // nearly called hung; the main loop's own pace (a busy machine) adds to it.
  EXPECT_LT(widest_gap_s, 15.0) << "seconds without WATCHDOG=1 during the flood";
  std::printf("widest gap between WATCHDOG=1 during the flood: %.1f s\n", widest_gap_s);
  EXPECT_EQ(Slurp(Log()).find("withholding WATCHDOG=1"), std::string::npos) << Slurp(Log());
  ::kill(pid_, SIGTERM);
  EXPECT_EQ(Wait(pid_), 0) << Slurp(Log());
  pid_ = -1;
}

TEST_F(Service, AReloadChangesTheRateLiveAndABrokenOneChangesNothing) {
  const std::string cfg = Config(
      "[camera]\npace = \"native\"\nfps = 40\nat_end = \"loop\"\n[selection]\npolicy = "
      "\"periodic\"\nrate = 0.1\n");
  Start(cfg);
  ASSERT_TRUE(WaitForLog(Log(), "started:", 30s)) << Slurp(Log());
  // The share selected over the next `frames` scored frames (counted, not
  // timed: a busy machine scores fewer frames a second).
  auto share = [&](double frames) {
    auto a = CtlJson("stats");
    nlohmann::json b;
    const bool enough = Eventually(
        [&] {
          b = CtlJson("stats");
          return b["frames_scored"].get<double>() - a["frames_scored"].get<double>() >= frames;
        },
        300s);
    const double scored = b["frames_scored"].get<double>() - a["frames_scored"].get<double>();
    const double selected = b["frames_selected"].get<double>() - a["frames_selected"].get<double>();
    return enough && scored > 0 ? selected / scored : -1;
  };
  share(40);  // past the first window and block
  const double before = share(120);
  EXPECT_NEAR(before, 0.1, 0.05);

  // A broken file: the daemon keeps its config and says where the error is.
  const std::string good = Slurp(cfg);
  std::ofstream(cfg) << good << "[selection]\nrate = 7\n";
  std::string out;
  EXPECT_EQ(Ctl("reload", &out), 1) << out;
  EXPECT_NE(out.find("framescope.toml:"), std::string::npos) << out;
  ASSERT_TRUE(WaitForLog(Log(), "config reload rejected", 60s));
  EXPECT_NEAR(share(80), 0.1, 0.05);

  // A good one: rate 0.5, applied between two frames.
  std::string edited = good;
  edited.replace(edited.find("rate = 0.1"), 10, "rate = 0.5");
  std::ofstream(cfg) << edited;
  ::kill(pid_, SIGHUP);
  ASSERT_TRUE(WaitForLog(Log(), "selection.rate = 0.1 -> 0.5: applied", 60s)) << Slurp(Log());
  share(20);  // frames valued before the reload may still be in flight
  EXPECT_NEAR(share(120), 0.5, 0.08);
  EXPECT_EQ(CtlJson("status")["selection"]["rate"].get<double>(), 0.5);
  // A key that cannot change live is named as such.
  std::ofstream(cfg) << edited << "[valuation]\nwindow = 7\n";
  EXPECT_EQ(Ctl("reload", &out), 0) << out;
  EXPECT_NE(Slurp(Log()).find("valuation.window = 5 -> 7: needs a restart"), std::string::npos);
  // Paused, nothing is selected; "select now" selects exactly the next frame.
  // Frames selected just before the pause may still be on their way to
  // disk (on a busy machine, for longer than any fixed sleep): wait until the
  // count holds still for 1.5 s, then it must stay so. A pause that did not
  // hold never holds still at rate 0.5.
  EXPECT_EQ(Ctl("pause"), 0);
  int paused = -1;
  ASSERT_TRUE(Eventually(
      [&] {
        const int earlier = CtlJson("stats")["frames_selected"].get<int>();
        std::this_thread::sleep_for(1500ms);
        paused = CtlJson("stats")["frames_selected"].get<int>();
        return paused == earlier;
      },
      60s));
  std::this_thread::sleep_for(3s);
  EXPECT_EQ(CtlJson("stats")["frames_selected"].get<int>(), paused);
  EXPECT_EQ(Ctl("select now"), 0);
  EXPECT_TRUE(Eventually(
      [&] { return CtlJson("stats")["frames_selected"].get<int>() >= paused + 1; }, 120s));
  share(20);  // and no more than that one, frames later
  EXPECT_EQ(CtlJson("stats")["frames_selected"].get<int>(), paused + 1);
}

TEST_F(Service, StatsAndStatusMatchTheCountersAndOperatorCommandsWork) {
  const std::string metrics = dir_.path() + "/framescope.prom";
  const std::string cfg =
      Config("[camera]\npace = \"max\"\nat_end = \"idle\"\n[metrics]\ntextfile = \"" + metrics +
             "\"\ninterval_ms = 500\n");
  Start(cfg);
  // The file ends and the camera idles: the counters stop moving (the last
  // window's frames wait for a segment end, so fewer than 795 are scored).
  nlohmann::json stats, previous;
  double age = -1;
  ASSERT_TRUE(Eventually(
      [&] {
        std::string out;
        // Reads 2 s apart: further apart than the store's counts are
        // refreshed (each second), so two equal reads have fresh gauges.
        std::this_thread::sleep_for(2s);
        if (Ctl("stats --json", &out) != 0) return false;
        previous = std::exchange(stats, nlohmann::json::parse(out, nullptr, false));
        // A gauge of time, not a counter: it grows while frames wait.
        age = stats.is_object() ? stats.value("oldest_pending_age_s", -1.0) : -1.0;
        if (stats.is_object()) stats.erase("oldest_pending_age_s");
        return stats.value("frames_captured", 0) == 795 && previous == stats;
      },
      240s))
      << Slurp(Log());
  // What stats says is what the store holds; with no oracle every selected
  // frame waits, and frames_pending says so (it is the store's count).
  const std::string db = dir_.path() + "/store/framescope.db";
  EXPECT_EQ(stats["frames_selected"].dump(), QueryText(db, "SELECT count(*) FROM frames"));
  EXPECT_EQ(stats["spool_bytes"].dump(), QueryText(db, "SELECT sum(jpeg_bytes) FROM frames"));
  EXPECT_EQ(stats["frames_pending"].dump(),
            QueryText(db, "SELECT count(*) FROM frames WHERE state = 'pending'"));
  EXPECT_GT(stats["frames_pending"].get<int>(), 0);
  EXPECT_GT(age, 0) << "the oldest pending frame's age";
  EXPECT_EQ(stats["frames_evicted"], 0) << "nothing labelled, nothing evicted";
  auto status = CtlJson("status");
  EXPECT_EQ(status["counters"]["frames_selected"], stats["frames_selected"]);
  EXPECT_EQ(status["selection"]["policy"], "block-topk");
  EXPECT_EQ(status["uplink"]["state"], "off");
  EXPECT_GT(status["capacities"]["frame_pool_slots"].get<int>(), 0);
  EXPECT_GT(status["control"]["requests_served"].get<int>(), 2);  // the stats calls above
  EXPECT_FALSE(status["control"]["socket_activated"].get<bool>());
  std::string human;
  EXPECT_EQ(Ctl("status", &human), 0);
  EXPECT_NE(human.find("selection: block-topk at rate 0.1"), std::string::npos) << human;
  // profile build: the frozen reservoir (256 frames of 528-d features) as a
  // profile file that valuation.mmd.profile takes.
  auto profile = CtlJson("profile build");
  EXPECT_EQ(profile["frames"], 256);
  EXPECT_EQ(profile["dim"], 528);
  {
    std::ifstream in(profile["path"].get<std::string>());
    std::string line;
    int lines = 0, commas = -1;
    while (std::getline(in, line))
      if (line[0] != '#') {
        ++lines;
        commas = static_cast<int>(std::count(line.begin(), line.end(), ','));
      }
    EXPECT_EQ(lines, 256);
    EXPECT_EQ(commas, 527);
  }
  // Exit codes scripts rely on.
  EXPECT_EQ(Ctl("flush"), 4) << "no oracle configured: not available";
  // The learning thread: no model yet, and nothing to roll back to.
  const auto models = CtlJson("model list");
  EXPECT_TRUE(models["active"].is_null()) << models.dump();
  EXPECT_TRUE(models["versions"].empty()) << models.dump();
  EXPECT_EQ(Ctl("model rollback 5", &human), 1) << human;
  EXPECT_EQ(Ctl("model rollback five"), 2);
  EXPECT_EQ(Ctl("model rollback"), 2);
  EXPECT_EQ(Ctl("retrain", &human), 0) << human;
  EXPECT_TRUE(CtlJson("status")["model"]["active_version"].is_null());
  EXPECT_EQ(Ctl("frobnicate"), 2);
  EXPECT_EQ(Ctl("pause", &human), 0) << human;
  EXPECT_TRUE(CtlJson("status")["selection"]["paused_by_operator"].get<bool>());
  EXPECT_EQ(Ctl("resume"), 0);
  ::kill(pid_, SIGTERM);
  EXPECT_EQ(Wait(pid_), 0);
  pid_ = -1;
  // What stats said is what the daemon printed at exit (the last window
  // and block are decided at exit, so not the scored and selected counts).
  const std::string log = Slurp(Log());
  for (const char* k : {"frames_captured", "frames_corrupt", "frames_skipped_overrun"})
    EXPECT_NE(log.find(std::string(k) + " " + stats[k].dump() + "\n"), std::string::npos) << k;
  EXPECT_EQ(Ctl("status"), 3) << "the daemon is gone: unreachable";
  // The Prometheus textfile, rewritten at exit with the final counters.
  const std::string prom = Slurp(metrics);
  EXPECT_NE(prom.find("# TYPE framescope_frames_captured_total counter\n"
                      "framescope_frames_captured_total 795\n"),
            std::string::npos)
      << prom;
  EXPECT_NE(prom.find("# TYPE framescope_spool_bytes gauge\n"), std::string::npos) << prom;
  EXPECT_NE(prom.find("framescope_uploads_ok_total 0\n"), std::string::npos) << prom;
  // frames_pending is the store's count when the file was written, after
  // the exit decided the last block and the spool thread read the counts a
  // last time: the store as it was left, not the stats read before the
  // stop (the 1 s refresh alone once left the last second's frames out).
  EXPECT_NE(prom.find("# TYPE framescope_frames_pending gauge\nframescope_frames_pending " +
                      QueryText(db, "SELECT count(*) FROM frames WHERE state = 'pending'") + "\n"),
            std::string::npos)
      << prom;
  EXPECT_NE(prom.find("# TYPE framescope_oldest_pending_age_seconds gauge\n"), std::string::npos)
      << prom;
  EXPECT_NE(prom.find("# TYPE framescope_frames_evicted_total counter\n"), std::string::npos)
      << prom;
  const std::string family = "# TYPE framescope_frames_pending ";
  EXPECT_EQ(prom.find(family, prom.find(family) + 1), std::string::npos)
      << "one frames_pending family, not two";
  EXPECT_FALSE(std::filesystem::exists(metrics + ".tmp"));
  // Latencies as histograms whose count is the frames they measured, the
  // states a Prometheus user alerts on, and the build.
  EXPECT_NE(prom.find("# TYPE framescope_capture_to_score_seconds histogram\n"), std::string::npos)
      << prom;
  // (The file was written at exit, after the last window's frames were
  // scored: compare with its own count, not the stats read before the stop.)
  const auto value_of = [&](const std::string& name) {
    const auto at = prom.find("\n" + name + " ");
    return at == std::string::npos
               ? std::string("missing")
               : prom.substr(at + name.size() + 2, prom.find('\n', at + 1) - at - name.size() - 2);
  };
  EXPECT_EQ(value_of("framescope_capture_to_score_seconds_count"),
            value_of("framescope_frames_scored_total"))
      << prom;
  EXPECT_EQ(value_of("framescope_capture_to_durable_seconds_count"),
            value_of("framescope_frames_selected_total"))
      << prom;
  EXPECT_NE(prom.find("framescope_uplink_state{state=\"off\"} 1\n"), std::string::npos) << prom;
  EXPECT_NE(prom.find("framescope_paused_by_operator 0\n"), std::string::npos) << prom;
  EXPECT_NE(prom.find("framescope_build_info{version=\""), std::string::npos) << prom;
  EXPECT_EQ(prom.find("no metric family"), std::string::npos) << "a stats key without HELP\n"
                                                              << prom;
  // Prometheus' own linter (issue 19: 38 problems once): HELP and TYPE for
  // every family, base units, _total counters.
  const std::string lint = dir_.path() + "/promtool.out";
  const int rc =
      std::system(("promtool check metrics <" + metrics + " >" + lint + " 2>&1").c_str());
  ASSERT_TRUE(WIFEXITED(rc)) << rc;
  EXPECT_NE(WEXITSTATUS(rc), 127) << "promtool is missing: tools/dev test installs Debian's "
                                     "prometheus package for it";
  EXPECT_EQ(WEXITSTATUS(rc), 0) << Slurp(lint) << "\n" << prom;
  EXPECT_EQ(Slurp(lint), "") << prom;
}

TEST_F(Service, StatusSaysWhyTheUplinkIsBackingOffAndWhenItTriesAgain) {
  // An oracle URL where nothing listens: every attempt is refused.
  const int port = framescope::testing::FreePort();
  std::ofstream(dir_.path() + "/token") << "t0ken\n";
  Start(
      Config("[camera]\npace = \"max\"\nat_end = \"idle\"\n[oracle]\nurl = "
             "\"https://127.0.0.1:" +
             std::to_string(port) + "\"\ntoken_file = \"" + dir_.path() +
             "/token\"\nbatch_frames = 1\nbackoff_max_ms = 60000\n"
             "[fleet]\nvehicle_id = \"car-7\"\n"));
  nlohmann::json up;
  ASSERT_TRUE(Eventually(
      [&] {
        std::string out;
        if (Ctl("status --json", &out) != 0) return false;
        auto j = nlohmann::json::parse(out, nullptr, false);
        if (!j.is_object()) return false;
        up = j["uplink"];
        return up.value("state", "") != "ok" && !up.value("last_error", "").empty() &&
               up["next_attempt_in_s"].is_number();
      },
      240s))
      << up.dump() << Slurp(Log());
  EXPECT_NE(up["last_error"].get<std::string>().find("127.0.0.1:" + std::to_string(port)),
            std::string::npos)
      << up.dump();
  EXPECT_GE(up["last_error_age_s"].get<double>(), 0);
  EXPECT_LE(up["next_attempt_in_s"].get<double>(), 60.0) << "at most backoff_max_ms away";
  std::string human;
  ASSERT_EQ(Ctl("status", &human), 0) << human;
  EXPECT_NE(human.find("           last error "), std::string::npos) << human;
  EXPECT_NE(human.find(" ago: "), std::string::npos) << human;
  EXPECT_NE(human.find("oracle https://127.0.0.1:" + std::to_string(port)), std::string::npos)
      << human;
  EXPECT_NE(human.find("; next try in "), std::string::npos) << human;
  EXPECT_NE(Slurp(Log()).find("as vehicle car-7, camera vtest"), std::string::npos);
}

TEST_F(Service, GarbageOnTheControlSocketChangesNothing) {
  const std::string cfg = Config("[camera]\npace = \"native\"\nat_end = \"loop\"\n");
  Start(cfg,
        {"ASAN_OPTIONS=detect_leaks=0:quarantine_size_mb=0:thread_local_quarantine_size_kb=0"});
  ASSERT_TRUE(Eventually([&] { return Ctl("status") == 0; }, 30s)) << Slurp(Log());
  // The pipeline's own warm-up, counted in frames (not seconds: a busy
  // machine scores fewer a second): past the MMD reservoir's 256 frames and
  // the first selections, so what it allocates once is allocated.
  ASSERT_TRUE(Eventually([&] { return CtlJson("stats").value("frames_scored", 0) >= 300; }, 300s))
      << Slurp(Log());
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, Socket().c_str(), sizeof a.sun_path - 1);
  const std::string oversized(10000, 'x');
  const std::vector<std::string> garbage = {"\n",
                                            "{\n",
                                            "[]\n",
                                            "{\"v\":2,\"cmd\":\"status\"}\n",
                                            "{\"v\":1}\n",
                                            "{\"v\":1,\"cmd\":\"nope\"}\n",
                                            std::string(5000, '[') + "\n",
                                            oversized,
                                            "{\"v\":1,\"cmd\":\"status\",\"args\":[]}\n",
                                            std::string("\0\xff\xfe\n", 4)};
  long rss_after_100 = 0;
  int answered = 0;
  for (int i = 0; i < 1000; ++i) {
    int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0) << i;
    const std::string& g = garbage[static_cast<std::size_t>(i) % garbage.size()];
    (void)!::send(fd, g.data(), g.size(), MSG_NOSIGNAL);
    timeval tv{10, 0};  // generous: the control thread shares a busy machine
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    char buf[512];
    ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n > 0 &&
        std::string(buf, static_cast<std::size_t>(n)).find("\"ok\":false") != std::string::npos)
      ++answered;
    ::close(fd);
    if (i == 100) rss_after_100 = RssKiB(pid_);
  }
  EXPECT_GE(answered, 900) << "every garbage request gets an error object";
  // The daemon's other threads work meanwhile (the pipeline stores picks,
  // SQLite's cache grows), the more the slower the machine: 1.2 MiB on a
  // busy CI run under ASan, 2026-12-24. A leak of 2.3 KiB or more a request
  // still crosses 2 MiB over these 900.
  EXPECT_LT(RssKiB(pid_) - rss_after_100, 2048) << "memory stays flat";
  EXPECT_EQ(Ctl("status"), 0) << "and the daemon still serves";
  ::kill(pid_, SIGTERM);
  EXPECT_EQ(Wait(pid_), 0) << Slurp(Log());
  pid_ = -1;
}

}  // namespace
