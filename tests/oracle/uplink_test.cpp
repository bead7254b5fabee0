// The uplink against an oracle that misbehaves in every way the issue
// names, over real TLS on loopback, with a real store. Every test ends the
// same way: once the oracle behaves, every frame is labelled exactly once,
// with exactly the labels the oracle gave it; nothing is lost or doubled.
#include "framescope/oracle/uplink.h"

#include <gtest/gtest.h>
#include <httplib.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <thread>

#include "../support/process.h"
#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"
#include "../support/tls.h"
#include "framescope/store/store.h"

namespace {

using namespace std::chrono_literals;
using framescope::testing::Eventually;
using framescope::testing::QueryText;
using framescope::testing::TempDir;
using framescope::testing::TestPki;
using namespace framescope::oracle;
namespace store = framescope::store;

enum class Mode {
  kOk,
  k500,
  k503RetryAfter,
  k429,
  kSlow,
  kHang,  // answers only once the mode changes (or after 60 s)
  kTruncated,
  kGarbage,
  k401,
  k413AboveTwo,
  k400WithTiny,  // a batch holding the tiny image is refused whole
  k307,          // a proxy redirects
  k404,          // no such model (a deployment being rolled out)
};

// A scripted OIP server. In kOk it labels image i of a request with
// (1 + its first byte % 3) person boxes, so the test knows what each frame
// must end up with; small images (< 100 bytes) get a per-image error.
class FaultyOracle {
 public:
  explicit FaultyOracle(const TestPki& pki)
      : http_(pki.path("server.pem").c_str(), pki.path("server.key").c_str()) {
    http_.Post("/v2/models/framescope-oracle/infer",
               [this](const httplib::Request& req, httplib::Response& res) { Infer(req, res); });
    http_.Get("/v2/health/ready", [this](const httplib::Request&, httplib::Response& res) {
      probes_.fetch_add(1);
      res.status = mode_.load() == Mode::kOk ? 200 : 503;
    });
    port_ = http_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { http_.listen_after_bind(); });
    // httplib 0.11's stop() does nothing until the listen loop runs: a test
    // that drops the oracle at once would otherwise hang in the destructor
    // (seen on a busy machine).
    for (int i = 0; i < 30000 && !http_.is_running(); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~FaultyOracle() {
    http_.stop();
    thread_.join();
  }
  void set_mode(Mode m) { mode_.store(m); }
  int posts() const { return posts_.load(); }
  int probes() const { return probes_.load(); }
  std::size_t largest_ok_batch() const { return largest_ok_batch_.load(); }
  std::string url() const { return "https://127.0.0.1:" + std::to_string(port_); }
  std::vector<std::chrono::steady_clock::time_point> post_times() {
    std::lock_guard lock(mu_);
    return times_;
  }
  static int ExpectedLabels(std::span<const std::uint8_t> jpeg) { return 1 + jpeg[2] % 3; }

 private:
  void Infer(const httplib::Request& req, httplib::Response& res) {
    posts_.fetch_add(1);
    {
      std::lock_guard lock(mu_);
      times_.push_back(std::chrono::steady_clock::now());
    }
    std::optional<std::string> hl;
    if (req.has_header(std::string(kHeaderLengthField)))
      hl = req.get_header_value(std::string(kHeaderLengthField));
    std::optional<std::string_view> hv;
    if (hl) hv = *hl;
    auto parsed = ParseInferRequest(req.body, hv, {});
    if (!parsed.ok()) {
      res.status = 400;
      res.set_content(EncodeError(parsed.status().message()), "application/json");
      return;
    }
    const std::size_t n = parsed->images.size();
    bool has_tiny = false;
    for (const auto& im : parsed->images) has_tiny |= im.size() < 100;
    switch (mode_.load()) {
      case Mode::k500:
        res.status = 500;
        res.set_content(EncodeError("boom"), "application/json");
        return;
      case Mode::k503RetryAfter:
        res.status = 503;
        res.set_header("Retry-After", "1");
        res.set_content(EncodeError("busy"), "application/json");
        return;
      case Mode::k429:
        res.status = 429;
        res.set_content(EncodeError("slow down"), "application/json");
        return;
      case Mode::kSlow:
        std::this_thread::sleep_for(1500ms);  // past the client's 1 s timeout
        break;
      case Mode::kHang:
        for (int i = 0; i < 1200 && mode_.load() == Mode::kHang; ++i)
          std::this_thread::sleep_for(50ms);
        break;
      case Mode::kTruncated:
        res.set_content_provider(100000, "application/json",
                                 [](std::size_t, std::size_t, httplib::DataSink& sink) {
                                   sink.write("{\"outputs\": [", 13);
                                   return false;  // hang up with most of the promised body unsent
                                 });
        return;
      case Mode::kGarbage:
        res.set_content("<html><body>502 Bad Gateway</body></html>", "text/html");
        return;
      case Mode::k401:
        res.status = 401;
        res.set_content(EncodeError("bearer token refused"), "application/json");
        return;
      case Mode::k413AboveTwo:
        if (n > 2) {
          res.status = 413;
          res.set_content(EncodeError("at most 2 images per request"), "application/json");
          return;
        }
        break;
      case Mode::k400WithTiny:
        if (has_tiny) {
          res.status = 400;
          res.set_content(EncodeError("cannot parse one of these"), "application/json");
          return;
        }
        break;
      case Mode::k307:
        res.status = 307;
        res.set_header("Location", "https://elsewhere.example/v2/models/framescope-oracle/infer");
        return;
      case Mode::k404:
        res.status = 404;
        res.set_content(EncodeError("no model framescope-oracle"), "application/json");
        return;
      case Mode::kOk:
        break;
    }
    InferResponse r;
    r.model_name = "framescope-oracle";
    r.model_version = "test-v1";
    r.errors.assign(n, "");
    for (std::size_t i = 0; i < n; ++i) {
      const auto& im = parsed->images[i];
      if (im.size() < 100) {
        r.errors[i] = "not a JPEG";
        continue;
      }
      for (int k = 0; k < ExpectedLabels(im); ++k)
        r.detections.push_back({{0, 0.9f, 1.0f * k, 2, 30, 40}, static_cast<std::int32_t>(i)});
    }
    std::size_t prev = largest_ok_batch_.load();
    while (n > prev && !largest_ok_batch_.compare_exchange_weak(prev, n)) {
    }
    Encoded e = EncodeInferResponse(r, parsed->binary_output);
    if (e.header_length)
      res.set_header(std::string(kHeaderLengthField), std::to_string(*e.header_length));
    res.set_content(e.body, e.header_length ? "application/octet-stream" : "application/json");
  }

  httplib::SSLServer http_;
  int port_ = 0;
  std::thread thread_;
  std::atomic<Mode> mode_{Mode::kOk};
  std::atomic<int> posts_{0}, probes_{0};
  std::atomic<std::size_t> largest_ok_batch_{0};
  std::mutex mu_;
  std::vector<std::chrono::steady_clock::time_point> times_;
};

class UplinkTest : public ::testing::Test {
 public:
  void SetUp() override {
    ASSERT_TRUE(pki_.ok());
    framescope::config::StoreConfig sc;
    sc.dir = dir_.path();
    auto s = store::Store::Open(sc);
    ASSERT_TRUE(s.ok()) << s.status().message();
    store_ = std::move(s).value();
    oracle_ = std::make_unique<FaultyOracle>(pki_);
  }

  // Frames with distinct bytes; `tiny` of them are too small to be images.
  void AddFrames(int n, int tiny = 0) {
    for (int i = 0; i < n + tiny; ++i) {
      std::vector<std::uint8_t> jpeg(i < n ? 2000 + 10 * i : 20, static_cast<std::uint8_t>(i));
      jpeg[0] = 0xFF, jpeg[1] = 0xD8, jpeg[2] = static_cast<std::uint8_t>(i);
      jpeg[jpeg.size() - 2] = 0xFF, jpeg[jpeg.size() - 1] = 0xD9;
      store::FrameRecord r{1, static_cast<std::uint64_t>(i), 1700000000000 + i, 0, 0, 0, 0, 1};
      auto id = store_->AddSelected(r, jpeg);
      ASSERT_TRUE(id.ok());
      expected_[*id] = i < n ? FaultyOracle::ExpectedLabels(jpeg) : -1;
    }
  }

  std::unique_ptr<Uplink> StartUplink(std::int64_t batch = 4, std::string url = "",
                                      std::int64_t timeout_ms = 1000) {
    UplinkOptions o;
    o.client.url = url.empty() ? oracle_->url() : url;
    o.client.ca_file = pki_.path("ca.pem");
    o.client.token = TestPki::token();
    o.client.timeout_ms = timeout_ms;
    o.client.connect_timeout_ms = 1000;
    o.store_dir = store_dir_.empty() ? dir_.path() : store_dir_;
    o.batch_frames = batch;
    o.batch_max_delay_ms = 100;
    o.backoff_initial_ms = 50;
    o.backoff_max_ms = 400;
    o.breaker_failures = 3;
    o.log = [this](int, const UplinkEvent&, std::string_view m) {
      std::lock_guard lock(log_mu_);
      log_ += std::string(m) + "\n";
    };
    auto u = Uplink::Create(o);
    EXPECT_TRUE(u.ok()) << u.status().message();
    (*u)->Start();
    return std::move(u).value();
  }

  std::string Q(const std::string& sql) {
    return QueryText(dir_.path() + "/framescope.db", sql.c_str());
  }
  int Count(const std::string& state) {
    return std::stoi(Q("SELECT count(*) FROM frames WHERE state = '" + state + "'"));
  }
  std::string Log() {
    std::lock_guard lock(log_mu_);
    return log_;
  }

  // Nothing lost, nothing doubled: every image frame labelled once with the
  // labels the oracle gave it, every tiny one failed with its reason.
  void ExpectAllLabelledExactlyOnce() {
    auto q = std::move(store::UploadQueue::Open(dir_.path())).value();
    for (const auto& [id, labels] : expected_) {
      std::string state = Q("SELECT state FROM frames WHERE id = " + std::to_string(id));
      if (labels < 0) {
        EXPECT_EQ(state, "failed") << id;
        EXPECT_NE(Q("SELECT note FROM frames WHERE id = " + std::to_string(id)).find("rejected"),
                  std::string::npos);
        continue;
      }
      EXPECT_EQ(state, "labeled") << id;
      EXPECT_EQ(static_cast<int>(q->LabelsOf(id)->size()), labels) << id;
    }
    EXPECT_EQ(Q("SELECT count(*) FROM frames"), std::to_string(expected_.size()));
  }

  // One query: two would race a batch going from 'uploading' back to
  // 'pending' (a refused batch retried one by one) between them.
  bool AllDone() {
    return Q("SELECT count(*) FROM frames WHERE state IN ('pending', 'uploading')") == "0";
  }

  TestPki pki_;
  TempDir dir_;
  std::string store_dir_;  // empty: dir_ (a test may use a store of its own)
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<FaultyOracle> oracle_;
  std::map<std::int64_t, int> expected_;  // frame id -> labels it must get (-1: must fail)
  std::mutex log_mu_;
  std::string log_;
};

TEST_F(UplinkTest, LabelsEveryFrameInBatchesAndAccountsTheBytes) {
  AddFrames(10);
  auto up = StartUplink(4);
  ASSERT_TRUE(Eventually([&] { return AllDone(); }, 20s));
  // The counters are added after the store records a batch: read them once
  // the thread has ended.
  up->RequestStop();
  up->Join();
  ExpectAllLabelledExactlyOnce();
  EXPECT_LE(oracle_->largest_ok_batch(), 4u);
  EXPECT_EQ(oracle_->posts(), 3);  // 4 + 4 + 2
  // Bytes are measured per upload and add up to the totals.
  const long long up_bytes = std::stoll(Q("SELECT sum(bytes_up) FROM uploads"));
  EXPECT_GT(up_bytes, 10 * 2000);
  EXPECT_EQ(static_cast<long long>(up->stats().bytes_up.load()), up_bytes);
  EXPECT_GT(std::stoll(Q("SELECT sum(bytes_down) FROM uploads")), 0);
  EXPECT_EQ(Q("SELECT DISTINCT model_version FROM labels"), "test-v1");
  // Beyond the JPEGs: headers and JSON, which the selector's budget is charged for.
  EXPECT_GT(up->stats().bytes_up_beyond_jpegs.load(), 0u);
  EXPECT_LT(up->stats().bytes_up_beyond_jpegs.load(), 3 * 1024u);  // ~600 bytes per request
}

// One test per failure: frames wait while it lasts, then all go through.
void RunFault(UplinkTest& t, FaultyOracle& oracle, Mode mode, int attempts_before_healing,
              const std::function<void(Uplink&)>& while_failing = {}) {
  oracle.set_mode(mode);
  const int labeled_before = t.Count("labeled");
  auto up = t.StartUplink(4);
  ASSERT_TRUE(Eventually([&] { return oracle.posts() >= attempts_before_healing; }, 30s))
      << "posts " << oracle.posts();
  EXPECT_EQ(t.Count("labeled"), labeled_before);
  EXPECT_EQ(t.Count("failed"), 0) << "a transient failure must not fail frames";
  if (while_failing) while_failing(*up);
  oracle.set_mode(Mode::kOk);
  ASSERT_TRUE(Eventually([&] { return t.AllDone(); }, 30s)) << t.Log();
  t.ExpectAllLabelledExactlyOnce();
}

TEST_F(UplinkTest, Http500IsRetriedWithBackoff) {
  AddFrames(6);
  RunFault(*this, *oracle_, Mode::k500, 3, [&](Uplink& up) {
    // The oracle counts a post when it arrives, the uplink its failure (and
    // then its state) once the answer is recorded: wait for the third.
    EXPECT_TRUE(Eventually(
        [&] {
          return up.stats().uploads_failed.load() >= 3u &&
                 up.stats().state.load() != CircuitState::kOk;
        },
        30s));
  });
  // The failure was logged once for the episode, and its end once.
  const std::string log = Log();
  std::size_t first = log.find("HTTP 500");
  ASSERT_NE(first, std::string::npos) << log;
  EXPECT_EQ(log.find("HTTP 500", first + 1), std::string::npos) << log;
  EXPECT_NE(log.find("oracle back after"), std::string::npos) << log;
}

TEST_F(UplinkTest, Http503RetryAfterIsHonoured) {
  AddFrames(4);
  RunFault(*this, *oracle_, Mode::k503RetryAfter, 2);
  auto times = oracle_->post_times();
  ASSERT_GE(times.size(), 2u);
  // Back-off alone would retry within 400 ms; Retry-After: 1 makes it wait.
  EXPECT_GE(times[1] - times[0], 950ms);
}

TEST_F(UplinkTest, Http429IsRetried) {
  AddFrames(4);
  RunFault(*this, *oracle_, Mode::k429, 2);
}

TEST_F(UplinkTest, ASlowOracleTimesOutAndIsRetried) {
  AddFrames(4);
  RunFault(*this, *oracle_, Mode::kSlow, 2);
}

TEST_F(UplinkTest, TruncatedAndGarbageBodiesAreRetried) {
  AddFrames(4);
  RunFault(*this, *oracle_, Mode::kTruncated, 2);
  AddFrames(3);
  RunFault(*this, *oracle_, Mode::kGarbage, oracle_->posts() + 2);
}

TEST_F(UplinkTest, A401KeepsFramesPendingUntilTheTokenIsAccepted) {
  AddFrames(4);
  RunFault(*this, *oracle_, Mode::k401, 2);
  EXPECT_NE(Log().find("bearer token refused"), std::string::npos);
}

// A redirect or a 404 is the deployment's fault, not the frames': they stay
// pending and go through once the oracle is back where oracle.url points,
// each sent once per attempt, never one by one (issue 21: 51 of 51 frames
// once ended failed, each re-sent alone first).
TEST_F(UplinkTest, ARedirectOrA404KeepsFramesPendingAndIsNotFollowed) {
  for (Mode mode : {Mode::k307, Mode::k404}) {
    AddFrames(5);
    const int posts_before = oracle_->posts();
    RunFault(*this, *oracle_, mode, posts_before + 3, [&](Uplink& up) {
      EXPECT_TRUE(Eventually([&] { return up.stats().uploads_failed.load() >= 3u; }, 30s));
      EXPECT_EQ(up.stats().frames_rejected.load(), 0u);
    });
  }
  const std::string log = Log();
  EXPECT_NE(log.find("HTTP 307 to https://elsewhere.example/"), std::string::npos) << log;
  EXPECT_NE(log.find("HTTP 404: no model framescope-oracle"), std::string::npos) << log;
  EXPECT_NE(log.find("a deployment fault"), std::string::npos) << log;
  EXPECT_EQ(log.find("one by one"), std::string::npos) << log;
}

TEST_F(UplinkTest, TheCircuitOpensAndProbesHealthInsteadOfPosting) {
  AddFrames(4);
  RunFault(*this, *oracle_, Mode::k500, 3, [&](Uplink& up) {
    ASSERT_TRUE(Eventually([&] { return up.stats().state.load() == CircuitState::kOpen; }, 10s));
    const int posts = oracle_->posts();
    ASSERT_TRUE(Eventually([&] { return oracle_->probes() >= 2; }, 10s));
    EXPECT_EQ(oracle_->posts(), posts) << "no batch is posted while the circuit is open";
  });
  EXPECT_NE(Log().find("circuit open"), std::string::npos);
}

TEST_F(UplinkTest, ATooLargeBatchIsHalved) {
  AddFrames(8);  // 8 refused, 4 refused, 2 accepted
  oracle_->set_mode(Mode::k413AboveTwo);
  auto up = StartUplink(8);
  ASSERT_TRUE(Eventually([&] { return AllDone(); }, 20s)) << Log();
  ExpectAllLabelledExactlyOnce();
  EXPECT_EQ(oracle_->largest_ok_batch(), 2u);
}

TEST_F(UplinkTest, ARefusedBatchIsRetriedOneByOneSoOnlyTheCulpritFails) {
  AddFrames(5, /*tiny=*/1);
  oracle_->set_mode(Mode::k400WithTiny);
  auto up = StartUplink(8);
  ASSERT_TRUE(Eventually([&] { return AllDone(); }, 20s)) << Log();
  ExpectAllLabelledExactlyOnce();
  EXPECT_NE(Q("SELECT note FROM frames WHERE state = 'failed'").find("HTTP 400"),
            std::string::npos);
}

TEST_F(UplinkTest, APerImageErrorFailsOnlyThatFrame) {
  AddFrames(5, /*tiny=*/1);
  auto up = StartUplink(8);
  ASSERT_TRUE(Eventually([&] { return AllDone(); }, 20s)) << Log();
  ExpectAllLabelledExactlyOnce();
  EXPECT_EQ(oracle_->posts(), 1);
  EXPECT_NE(Q("SELECT note FROM frames WHERE state = 'failed'").find("not a JPEG"),
            std::string::npos);
}

TEST_F(UplinkTest, AnOracleThatIsNotThereYetIsWaitedFor) {
  AddFrames(4);
  const std::string url = oracle_->url();
  oracle_.reset();  // nothing listens on the port any more: connection refused
  auto up = StartUplink(4, url);
  EXPECT_TRUE(Eventually([&] { return up->stats().uploads_failed.load() >= 1; }, 30s));
  // The next attempt may have claimed them again by now (a busy machine can
  // hold this thread past the back-off): waiting, not lost and not failed.
  EXPECT_EQ(Q("SELECT count(*) FROM frames WHERE state IN ('pending', 'uploading')"), "4");
  EXPECT_EQ(Count("failed"), 0);
  up->RequestStop();
  up->Join();
  EXPECT_EQ(Count("uploading"), 0);
  EXPECT_EQ(Count("pending"), 4);
}

TEST_F(UplinkTest, StopCancelsAnUploadInFlightAndKeepsItsFrames) {
  AddFrames(4);
  // The oracle holds the request and the client would wait 60 s for it: a
  // stop that did not cancel would take that long. The bound leaves a busy
  // machine ample room and is still far from it.
  oracle_->set_mode(Mode::kHang);
  auto up = StartUplink(4, "", /*timeout_ms=*/60000);
  ASSERT_TRUE(Eventually([&] { return oracle_->posts() >= 1; }, 30s));
  const auto t0 = std::chrono::steady_clock::now();
  up->RequestStop();
  up->Join();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 20s);
  oracle_->set_mode(Mode::kOk);  // lets the held request go
  EXPECT_EQ(Count("pending"), 4);
  EXPECT_EQ(Count("uploading"), 0);
}

// A store on a full disk (a 4 MiB tmpfs, as root; no reserve left): the
// uplink neither ends nor loses a frame, and records every label once there
// is room again.
TEST_F(UplinkTest, AFullDiskIsWaitedOutAndNothingIsLost) {
  TempDir full;
  const std::string dir = full.path() + "/store";
  std::filesystem::create_directories(dir);
  ASSERT_EQ(std::system(("mount -t tmpfs -o size=4m framescope-test " + dir).c_str()), 0)
      << "this test mounts a tmpfs: run the tests as root (tools/dev test does)";
  {
    framescope::config::StoreConfig sc;
    sc.dir = dir;
    sc.reserve_bytes = 0;
    auto s = store::Store::Open(sc);
    ASSERT_TRUE(s.ok()) << s.status().message();
    store_ = std::move(s).value();  // AddFrames writes here
  }
  AddFrames(6);
  for (const char* bs : {"64k", "4k"})
    std::system(
        ("dd if=/dev/zero bs=" + std::string(bs) + " of=" + dir + "/filler-" + bs + " 2>/dev/null")
            .c_str());
  store_dir_ = dir;
  auto up = StartUplink(4, "", /*timeout_ms=*/5000);
  ASSERT_TRUE(
      Eventually([&] { return Log().find("the store cannot record") != std::string::npos; }, 60s))
      << Log();
  const std::string db = dir + "/framescope.db";
  EXPECT_FALSE(up->Finished()) << "the uplink goes on";
  EXPECT_EQ(QueryText(db, "SELECT count(*) FROM frames WHERE state = 'labeled'"), "0");
  EXPECT_EQ(QueryText(db, "SELECT count(*) FROM frames"), "6") << "nothing lost";
  std::filesystem::remove(dir + "/filler-64k");
  std::filesystem::remove(dir + "/filler-4k");
  EXPECT_TRUE(Eventually(
      [&] { return QueryText(db, "SELECT count(*) FROM frames WHERE state = 'labeled'") == "6"; },
      60s))
      << Log();
  EXPECT_NE(Log().find("the store records again"), std::string::npos) << Log();
  up->RequestStop();
  up->Join();
  EXPECT_TRUE(up->error().ok()) << up->error().message();
  auto q = std::move(store::UploadQueue::Open(dir)).value();
  for (const auto& [id, labels] : expected_)
    EXPECT_EQ(static_cast<int>(q->LabelsOf(id)->size()), labels) << "frame " << id << ", once";
  q.reset();
  up.reset();
  store_.reset();
  std::system(("umount " + dir).c_str());
}

TEST_F(UplinkTest, DrainUploadsWhatIsPendingThenEnds) {
  AddFrames(3);
  auto up = StartUplink(16);  // a batch that would wait for more frames
  up->Drain(std::chrono::steady_clock::now() + 20s);
  ASSERT_TRUE(Eventually([&] { return up->Finished(); }, 20s));
  ExpectAllLabelledExactlyOnce();
  EXPECT_TRUE(up->error().ok());
}

}  // namespace
