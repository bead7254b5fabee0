#include "framescope/oracle/uplink.h"

#include <algorithm>
#include <cstdio>

#include "framescope/base/human_format.h"
#include "framescope/base/read_file.h"

namespace framescope::oracle {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr int kErr = 3, kWarning = 4, kNotice = 5, kInfo = 6;
constexpr milliseconds kIdlePoll{1000};  // re-count pending even without a Wake
// A full store is retried at this pace: room comes from retention (each
// spool pass) or the operator, not from the oracle, so no back-off.
constexpr milliseconds kStoreRetry{5000};

std::int64_t WallMs() {
  return std::chrono::duration_cast<milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

Uplink::Uplink(const UplinkOptions& options, std::unique_ptr<Client> client,
               std::unique_ptr<store::UploadQueue> queue)
    : options_(options),
      client_(std::move(client)),
      queue_(std::move(queue)),
      breaker_(options.breaker_failures, {options.backoff_initial_ms, options.backoff_max_ms},
               options.seed * 0x9E3779B97F4A7C15ull + 1),
      batch_limit_(static_cast<std::size_t>(options.batch_frames)) {
  if (options.stats) {
    stats_ = options.stats;
  } else {
    own_stats_ = std::make_unique<UplinkStats>();
    stats_ = own_stats_.get();
  }
}

Uplink::~Uplink() {
  RequestStop();
  Join();
}

Result<std::unique_ptr<Uplink>> Uplink::Create(const UplinkOptions& options) {
  std::unique_ptr<Uplink> u(new Uplink(options, nullptr, nullptr));
  ClientOptions c = options.client;
  c.cancel = &u->cancel_;  // the Uplink owns the flag; its address is stable
  FS_ASSIGN_OR_RETURN(auto client, Client::Create(c));
  FS_ASSIGN_OR_RETURN(auto queue, store::UploadQueue::Open(options.store_dir));
  u->client_ = std::move(client);
  u->queue_ = std::move(queue);
  return u;
}

void Uplink::Start() {
  beat_ns_.store(Clock::now().time_since_epoch().count(), std::memory_order_relaxed);
  thread_ = std::thread([this] { Loop(); });
}

void Uplink::Wake() {
  std::lock_guard lock(mu_);
  woken_ = true;
  cv_.notify_one();
}

void Uplink::Flush() {
  std::lock_guard lock(mu_);
  flush_ = true;
  woken_ = true;
  cv_.notify_one();
}

void Uplink::Drain(Clock::time_point deadline) {
  std::lock_guard lock(mu_);
  draining_ = true;
  drain_deadline_ = deadline;
  woken_ = true;
  cv_.notify_one();
}

void Uplink::RequestStop() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
    cv_.notify_one();
  }
  // Relaxed: the client only polls it; the mutex above orders the rest.
  cancel_.store(true, std::memory_order_relaxed);
}

void Uplink::Join() {
  if (thread_.joinable()) thread_.join();
}

Status Uplink::error() const {
  std::lock_guard lock(error_mu_);
  return error_;
}

void Uplink::Log(int priority, const std::string& message, const UplinkEvent& event) const {
  if (options_.log) options_.log(priority, event, message);
}

void Uplink::WaitFor(milliseconds d) {
  std::unique_lock lock(mu_);
  // At most a second at a time, so the thread beats for the watchdog while
  // it backs off; the loop re-checks and waits again.
  cv_.wait_for(lock, std::min(d, milliseconds(1000)),
               [&] { return stop_ || woken_; });  // one-shot: a wake is consumed here
  woken_ = false;
}

bool Uplink::WaitForStore(const Status& why) {
  // The reserve is for this: the database records on a full disk.
  const bool released = queue_->ReleaseReserve();
  if (!store_full_)
    Log(kWarning, "uplink: " + why.message() + " (the store cannot record; " +
                      (released ? "released the store.reserve_bytes reserve; " : "") +
                      "frames stay in the store, retrying every " +
                      std::to_string(kStoreRetry.count() / 1000) + " s)");
  if (released) return true;  // try again at once, with the reserve's room
  store_full_ = true;
  const auto until = Clock::now() + kStoreRetry;
  for (;;) {
    beat_ns_.store(Clock::now().time_since_epoch().count(), std::memory_order_relaxed);
    {
      std::lock_guard lock(mu_);
      if (stop_) return false;
    }
    const auto now = Clock::now();
    if (now >= until) return true;
    WaitFor(std::chrono::duration_cast<milliseconds>(until - now) + milliseconds(1));
  }
}

void Uplink::StoreRecords() {
  if (store_full_) Log(kNotice, "uplink: the store records again");
  store_full_ = false;
}

void UplinkStats::RecordFailure(std::string message) {
  std::lock_guard lock(failure_mu_);
  failure_.message = std::move(message);
  failure_.at_steady_ns = Clock::now().time_since_epoch().count();
}

UplinkStats::Failure UplinkStats::last_failure() const {
  std::lock_guard lock(failure_mu_);
  return failure_;
}

void Uplink::Loop() {
  // When the oldest frame not yet sent was first seen (batch_max_delay_ms).
  Clock::time_point first_pending{};
  bool have_first_pending = false;
  Clock::time_point next_attempt = Clock::now();
  while (true) {
    beat_ns_.store(Clock::now().time_since_epoch().count(), std::memory_order_relaxed);
    bool draining, flush;
    Clock::time_point deadline;
    {
      std::lock_guard lock(mu_);
      if (stop_) break;
      draining = draining_;
      flush = flush_;
      deadline = drain_deadline_;
    }
    if (options_.store_ready && !options_.store_ready()) {
      WaitFor(kIdlePoll);
      continue;
    }
    const auto now = Clock::now();
    auto pending = queue_->CountPending();
    if (!pending.ok()) {
      std::lock_guard lock(error_mu_);
      error_ = pending.status();
      break;
    }
    stats_->frames_pending.store(static_cast<std::uint64_t>(*pending), std::memory_order_relaxed);
    if (*pending == 0) {
      if (draining) break;
      if (flush) {
        std::lock_guard lock(mu_);
        flush_ = false;  // everything that was pending went
      }
      have_first_pending = false;
      WaitFor(kIdlePoll);
      continue;
    }
    if (draining && now >= deadline) {
      Log(kWarning, "uplink: drain timed out with " + std::to_string(*pending) +
                        " frame(s) pending; they stay in the store for the next start");
      break;
    }
    if (!have_first_pending) {
      first_pending = now;
      have_first_pending = true;
    }
    if (now < next_attempt) {
      WaitFor(std::chrono::duration_cast<milliseconds>(next_attempt - now) + milliseconds(1));
      continue;
    }
    if (breaker_.probe_first()) {
      // Circuit open: probe before posting anything.
      Reply probe = client_->Ready();
      if (!probe.status.ok()) {
        stats_->RecordFailure("health probe: " + probe.status.message());
        next_attempt = Clock::now() + breaker_.Failure(probe.retry_after_s);
        stats_->next_attempt_steady_ns.store(next_attempt.time_since_epoch().count(),
                                             std::memory_order_relaxed);
        continue;
      }
      Log(kNotice, "uplink: oracle ready again; trying one batch");
    }
    const auto waited = std::chrono::duration_cast<milliseconds>(now - first_pending);
    if (!draining && !flush && *pending < options_.batch_frames &&
        waited.count() < options_.batch_max_delay_ms) {
      WaitFor(milliseconds(options_.batch_max_delay_ms) - waited + milliseconds(1));
      continue;
    }
    std::size_t limit = std::min(static_cast<std::size_t>(options_.batch_frames), batch_limit_);
    if (one_by_one_ > 0) limit = 1;
    bool transient = false;
    Status s = UploadBatch(limit, transient);
    if (s.code() == Code::kUnavailable) {
      // The store is full (issue: a full disk must not stop the daemon):
      // nothing was claimed, or the batch stays claimed and the next start
      // requeues it. Retention or the operator makes room; try again.
      WaitForStore(s);
      continue;
    }
    if (!s.ok()) {
      Log(kErr, "uplink: " + s.message());
      std::lock_guard lock(error_mu_);
      error_ = s;
      break;
    }
    have_first_pending = false;
    if (transient) {
      const bool was_open = breaker_.state() == CircuitState::kOpen;
      next_attempt = Clock::now() + breaker_.Failure(pending_retry_after_);
      if (!was_open && breaker_.state() == CircuitState::kOpen)
        Log(kWarning, "uplink: circuit open after " + std::to_string(breaker_.failures_in_row()) +
                          " failed attempts; probing /v2/health/ready until the oracle answers");
      stats_->state.store(breaker_.state(), std::memory_order_relaxed);
      stats_->next_attempt_steady_ns.store(next_attempt.time_since_epoch().count(),
                                           std::memory_order_relaxed);
    } else {
      if (const int failures = breaker_.Success(); failures > 0)
        Log(kNotice, "uplink: oracle back after " + std::to_string(failures) + " failed attempt(s)",
            {UplinkEvent::kBack, failures, 0, 0, 0});
      episode_error_.clear();
      stats_->state.store(CircuitState::kOk, std::memory_order_relaxed);
      stats_->next_attempt_steady_ns.store(0, std::memory_order_relaxed);
      next_attempt = Clock::now();
    }
    pending_retry_after_.reset();
  }
  done_.store(true, std::memory_order_release);
}

Status Uplink::UploadBatch(std::size_t max_frames, bool& transient) {
  auto claimed = queue_->Claim(max_frames);
  if (!claimed.ok()) return claimed.status();  // kUnavailable: nothing claimed
  StoreRecords();
  std::vector<store::PendingFrame>& frames = *claimed;
  if (frames.empty()) return Status::Ok();
  std::vector<store::FrameOutcome> outcomes(frames.size());
  std::vector<std::vector<std::uint8_t>> jpegs(frames.size());
  std::vector<std::span<const std::uint8_t>> images;
  std::vector<std::size_t> sent;  // index in `frames` of each image sent
  for (std::size_t i = 0; i < frames.size(); ++i) {
    outcomes[i].id = frames[i].id;
    if (Status r = ReadFileInto(frames[i].jpeg_path, jpegs[i], "spool file"); !r.ok()) {
      outcomes[i].outcome = store::Outcome::kRejected;  // nothing to send, ever
      outcomes[i].reason = r.message();
      continue;
    }
    images.emplace_back(jpegs[i]);
    sent.push_back(i);
  }
  store::UploadRecord rec;
  rec.started_at_ms = WallMs();
  Reply reply;
  if (!images.empty()) {
    reply = client_->Infer(images);
    rec.bytes_up = reply.bytes_up;
    rec.bytes_down = reply.bytes_down;
    rec.latency_ms = reply.latency_ms;
    rec.http_status = reply.http_status;
    rec.model_version = reply.response.model_version;
    if (!reply.status.ok()) rec.error = reply.status.message();
  }
  const Code code = reply.status.code();
  const std::size_t n = sent.size();
  for (std::size_t k = 0; k < n; ++k) {
    store::FrameOutcome& o = outcomes[sent[k]];
    if (reply.status.ok()) {
      const std::string& err = reply.response.errors[k];
      if (!err.empty()) {
        o.outcome = store::Outcome::kRejected;
        o.reason = err;
      } else {
        o.outcome = store::Outcome::kLabeled;
      }
    } else if ((code == Code::kTooLarge || code == Code::kInvalidArgument) && n == 1) {
      o.outcome = store::Outcome::kRejected;
      o.reason = reply.status.message();
    } else {
      o.outcome = store::Outcome::kRetry;
    }
  }
  std::size_t labels = 0;
  if (reply.status.ok()) {
    for (const Detection& d : reply.response.detections) {
      store::FrameOutcome& o = outcomes[sent[static_cast<std::size_t>(d.image)]];
      if (o.outcome != store::Outcome::kLabeled) continue;
      o.labels.push_back(d);  // the detection's box
      ++labels;
    }
  }
  // The labels are in hand: on a full disk, keep them (one batch, bounded)
  // and record them once there is room, rather than asking again. If the
  // daemon stops first, the frames stay 'uploading' and the next start
  // requeues them (docs/store-schema.md, "Start-up reconciliation").
  auto finished = queue_->Finish(rec, outcomes);
  while (!finished.ok() && finished.status().code() == Code::kUnavailable) {
    if (!WaitForStore(finished.status())) return finished.status();
    finished = queue_->Finish(rec, outcomes);
  }
  if (!finished.ok()) return finished.status();
  StoreRecords();

  stats_->bytes_up.fetch_add(static_cast<std::uint64_t>(rec.bytes_up), std::memory_order_relaxed);
  std::int64_t first_time_jpegs = 0;
  for (std::size_t k = 0; k < sent.size(); ++k)
    if (frames[sent[k]].attempts == 1) first_time_jpegs += frames[sent[k]].jpeg_bytes;
  if (rec.bytes_up > first_time_jpegs)
    stats_->bytes_up_beyond_jpegs.fetch_add(
        static_cast<std::uint64_t>(rec.bytes_up - first_time_jpegs), std::memory_order_relaxed);
  stats_->bytes_down.fetch_add(static_cast<std::uint64_t>(rec.bytes_down),
                               std::memory_order_relaxed);
  std::size_t labeled = 0, rejected = 0;
  for (const auto& o : outcomes) {
    labeled += o.outcome == store::Outcome::kLabeled;
    rejected += o.outcome == store::Outcome::kRejected;
    if (o.outcome == store::Outcome::kRejected)
      Log(kWarning, "uplink: frame " + std::to_string(o.id) + " failed: " + o.reason,
          {UplinkEvent::kFrameRejected, 1, 0, 0, o.id});
  }
  stats_->frames_labeled.fetch_add(labeled, std::memory_order_relaxed);
  stats_->frames_rejected.fetch_add(rejected, std::memory_order_relaxed);
  stats_->labels.fetch_add(labels, std::memory_order_relaxed);
  if (one_by_one_ > 0 && frames.size() == 1) --one_by_one_;

  if (reply.status.ok() || images.empty()) {
    stats_->uploads_ok.fetch_add(1, std::memory_order_relaxed);
    char line[256];
    std::snprintf(
        line, sizeof line,
        "uplink: batch of %zu labelled: %zu labels, %zu rejected, up %s, down %s, %lld ms, "
        "model %s",
        n, labels, rejected, FormatBytes(static_cast<double>(rec.bytes_up)).c_str(),
        FormatBytes(static_cast<double>(rec.bytes_down)).c_str(),
        static_cast<long long>(rec.latency_ms), rec.model_version.c_str());
    Log(kInfo, line,
        {UplinkEvent::kBatchUploaded, static_cast<std::int64_t>(n), rec.bytes_up, rec.bytes_down,
         0});
    return Status::Ok();
  }
  stats_->uploads_failed.fetch_add(1, std::memory_order_relaxed);
  if (code == Code::kTooLarge && n > 1) {
    batch_limit_ = std::max<std::size_t>(1, n / 2);
    Log(kWarning, "uplink: " + reply.status.message() + "; batches now at most " +
                      std::to_string(batch_limit_) + " frames");
    return Status::Ok();
  }
  if (code == Code::kInvalidArgument && n > 1) {
    one_by_one_ = n;
    Log(kWarning, "uplink: " + reply.status.message() + "; retrying these " + std::to_string(n) +
                      " frames one by one");
    return Status::Ok();
  }
  if (code == Code::kTooLarge || code == Code::kInvalidArgument) return Status::Ok();
  transient = true;
  stats_->RecordFailure(reply.status.message());
  // Once per episode (and again if the reason changes), not once per attempt.
  if (reply.status.message() != episode_error_) {
    episode_error_ = reply.status.message();
    Log(kWarning, "uplink: " + episode_error_ + " (frames stay pending; retrying with back-off)",
        {UplinkEvent::kUnreachable, static_cast<std::int64_t>(n), 0, 0, 0});
  }
  pending_retry_after_ = reply.retry_after_s;
  return Status::Ok();
}

}  // namespace framescope::oracle
