// The uplink thread: pending frames from the store, in batches, to the
// oracle; labels back into the store (docs/architecture.md, "The way a frame
// travels").
//
// Batching: a batch goes when `batch_frames` are pending, or when the first
// pending frame has waited `batch_max_delay_ms`, or at once when draining.
// Failure handling (Client's classes):
//   transient (kUnavailable, kPermissionDenied)  the frames go back to
//       pending; the next attempt waits an exponential back-off with full
//       jitter (backoff_initial_ms doubling up to backoff_max_ms), or the
//       server's Retry-After if longer. After `breaker_failures` failures in
//       a row the circuit opens: no batch is posted until a probe of
//       /v2/health/ready (one per back-off period) answers 200.
//   kTooLarge  the batch is halved; a single frame over the limit fails.
//   kInvalidArgument  the frames are retried one by one, so only the one the
//       server refuses fails ('failed', with the server's reason).
//   per-image errors in a 200 (ERRORS[i]): that frame fails, the rest are labelled.
// A frame is never lost: until it is 'labeled' or 'failed' it is 'pending'
// or 'uploading' in the store, and Store::Open requeues 'uploading'.
//
// Episodes are logged once when they start and once when they end (with a
// count), never once per attempt.
// Thread-safety: Start, RequestStop, Drain, Join on the owning thread;
// Wake from any thread; stats() from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>

#include "framescope/base/status.h"
#include "framescope/oracle/breaker.h"
#include "framescope/oracle/client.h"
#include "framescope/store/upload_queue.h"

namespace framescope::oracle {

// What a log line is about, for the daemon's journal fields and MESSAGE_IDs.
struct UplinkEvent {
  enum Kind { kOther, kBatchUploaded, kUnreachable, kBack, kFrameRejected };
  Kind kind = kOther;
  std::int64_t frames = 0, bytes_up = 0, bytes_down = 0, frame_id = 0;
};

struct UplinkOptions {
  ClientOptions client;
  std::string store_dir;
  std::int64_t batch_frames = 16;
  std::int64_t batch_max_delay_ms = 2000;
  std::int64_t backoff_initial_ms = 500;
  std::int64_t backoff_max_ms = 60000;
  int breaker_failures = 5;
  std::uint64_t seed = 1;  // jitter
  // (syslog priority, what it is about, message); called from the uplink thread.
  std::function<void(int priority, const UplinkEvent& event, std::string_view message)> log;
  // Where the counters go; null: the Uplink keeps its own. The daemon passes
  // its own so that totals (and the budget's byte count) survive an uplink
  // replaced by a reload. Must outlive the Uplink.
  struct UplinkStats* stats = nullptr;
  // Null, or false while the store is not reconciled (a start on a full
  // disk, store.h): nothing is claimed until then, so reconciling never
  // requeues a frame this uplink has in flight. Called from the uplink
  // thread.
  std::function<bool()> store_ready;
};

// Written by the uplink thread, read by any (relaxed: statistics).
struct UplinkStats {
  std::atomic<std::uint64_t> uploads_ok{0}, uploads_failed{0};
  std::atomic<std::uint64_t> frames_labeled{0}, frames_rejected{0}, labels{0};
  std::atomic<std::uint64_t> bytes_up{0}, bytes_down{0};
  // bytes_up minus the JPEG bytes of frames sent for the first time: what
  // the selector's budget has not charged yet (Pipeline::AttachUplink).
  std::atomic<std::uint64_t> bytes_up_beyond_jpegs{0};
  std::atomic<std::uint64_t> frames_pending{0};
  std::atomic<CircuitState> state{CircuitState::kOk};
  // When the next attempt (a batch, or a probe with the circuit open) is
  // due, in steady-clock nanoseconds; 0: as soon as frames are pending.
  std::atomic<std::int64_t> next_attempt_steady_ns{0};

  // Why the last attempt failed, and when (steady clock); kept after the
  // oracle comes back, so an operator sees what happened last.
  struct Failure {
    std::string message;  // "" until an attempt fails
    std::int64_t at_steady_ns = 0;
  };
  void RecordFailure(std::string message);
  Failure last_failure() const;

 private:
  mutable std::mutex failure_mu_;  // a string cannot be an atomic
  Failure failure_;
};

class Uplink {
 public:
  static Result<std::unique_ptr<Uplink>> Create(const UplinkOptions& options);
  ~Uplink();

  void Start();
  // New frames are pending (the spool thread calls this after a commit).
  void Wake();
  // Upload what is pending now, without waiting for a full batch (framescopectl flush).
  void Flush();
  // Upload everything pending, then stop; gives up at `deadline`.
  void Drain(std::chrono::steady_clock::time_point deadline);
  // Stops soon: an upload in flight is cancelled, its frames stay pending.
  void RequestStop();
  void Join();
  bool Finished() const { return done_.load(std::memory_order_acquire); }
  // The first error the thread could not handle (the store failing).
  Status error() const;
  const UplinkStats& stats() const { return *stats_; }
  // Watchdog: steady-clock nanoseconds of the thread's last loop iteration.
  // A live thread beats at least once a second, or once per request, which
  // takes at most connect_timeout_ms + timeout_ms.
  std::int64_t last_beat_ns() const { return beat_ns_.load(std::memory_order_relaxed); }

 private:
  Uplink(const UplinkOptions& options, std::unique_ptr<Client> client,
         std::unique_ptr<store::UploadQueue> queue);
  void Loop();
  Status UploadBatch(std::size_t max_frames, bool& transient_failure);
  // The store could not record (kUnavailable: its disk is full). Says so
  // once per episode, beats, waits kStoreRetry; false once stopping.
  bool WaitForStore(const Status& why);
  void StoreRecords();  // ends a WaitForStore episode
  void WaitFor(std::chrono::milliseconds d);
  void Log(int priority, const std::string& message, const UplinkEvent& event = {}) const;

  UplinkOptions options_;
  std::atomic<bool> cancel_{false};  // polled by the client during a transfer
  std::unique_ptr<Client> client_;
  std::unique_ptr<store::UploadQueue> queue_;
  std::unique_ptr<UplinkStats> own_stats_;
  UplinkStats* stats_ = nullptr;

  std::mutex mu_;
  std::condition_variable cv_;
  bool woken_ = false;  // guarded by mu_
  bool stop_ = false;   // guarded by mu_
  bool draining_ = false;
  bool flush_ = false;  // guarded by mu_
  std::chrono::steady_clock::time_point drain_deadline_{};
  std::atomic<bool> done_{false};
  std::atomic<std::int64_t> beat_ns_{0};  // relaxed: a liveness timestamp
  mutable std::mutex error_mu_;
  Status error_;

  // Uplink thread state.
  CircuitBreaker breaker_;
  std::size_t batch_limit_ = 0;  // lowered by 413
  std::size_t one_by_one_ = 0;   // frames to send singly after a 4xx
  std::string episode_error_;
  bool store_full_ = false;  // an episode of WaitForStore, ended by the next record
  std::optional<std::int64_t> pending_retry_after_;  // the last failure's Retry-After
  std::thread thread_;
};

}  // namespace framescope::oracle
