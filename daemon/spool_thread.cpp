// The pipeline's spool thread (pipeline.h): each selected frame made
// durable in the store before it counts, retention's evictions, the FL-MMD
// reference saved once, and selection paused while the spool or the disk is
// full.
#include <algorithm>

#include "log.h"
#include "message_ids.h"
#include "pipeline.h"
#include "pipeline_internal.h"

namespace framescope::daemon {

using pipeline_internal::Clock;
using pipeline_internal::kResumeMarginBytes;
using pipeline_internal::kWaitSlice;
using pipeline_internal::NowNs;
using pipeline_internal::StoreMax;

bool Pipeline::ResumeAllowed(std::uint64_t next_bytes) {
  // Room for a frame like the one that did not fit: retention empties the
  // spool only to its low-water mark, so a fixed margin could exceed it.
  if (static_cast<std::int64_t>(store_->spool_bytes() + next_bytes) > store_->quota_bytes())
    return false;
  // A store opened on a full disk reconciles first (store.h).
  if (!store_->reconciled()) {
    if (!store_->FinishReconcile().ok()) return false;
    for (const std::string& note : store_->reconcile_report().notes)
      Log(kNotice, "store: %s", note.c_str());
    // Release: pairs with the uplink's acquire (Counters::store_reconciled).
    counters_.store_reconciled.store(true, std::memory_order_release);
  }
  // The disk: the reserve first (selection must never eat the space the
  // database needs on a full disk), then room for the frame.
  if (store_->reserve_bytes() > 0 && !store_->HoldReserve()) return false;
  counters_.reserve_held.store(store_->reserve_held(), std::memory_order_relaxed);
  return store_->FreeBytes() >= static_cast<std::int64_t>(next_bytes) + kResumeMarginBytes;
}

void Pipeline::SpoolLoop() {
  counters_.spool_bytes.store(store_->spool_bytes(), std::memory_order_relaxed);
  Clock::time_point paused_since{};
  std::uint64_t lost_in_episode = 0;
  std::uint64_t refused_bytes = 0;  // the frame that found the spool full
  bool reference_unsaved = false;   // reference_rows_ handed over, not yet saved
  int reference_failures = 0;
  Clock::time_point next_reference_try{};
  counters_.reserve_held.store(store_->reserve_held(), std::memory_order_relaxed);
  // Once per episode. A full disk gives the reserve to the database at
  // once: retention's marks and evictions, the uplink's labels and the
  // counts must still be written (docs/store-schema.md, "A full disk").
  auto pause = [&](const Status& why, bool disk) {
    if (counters_.selection_paused.exchange(true, std::memory_order_relaxed)) return;
    paused_since = Clock::now();
    lost_in_episode = 0;
    counters_.disk_full.store(disk, std::memory_order_relaxed);
    if (!disk) {
      LogEvent(kWarning, kMsgSpoolQuotaReached, {}, "selection paused: %s", why.message().c_str());
      return;
    }
    // The store may have released it already, to record the frame whose
    // row met the full disk (Store::AddSelected); the gauge, refreshed from
    // the file every second, still says it was held. A start without room
    // for it released nothing.
    const bool released =
        store_->ReleaseReserve() || counters_.reserve_held.load(std::memory_order_relaxed);
    counters_.reserve_held.store(false, std::memory_order_relaxed);
    LogEvent(kWarning, kMsgDiskFull,
             {{"FRAMESCOPE_FREE_BYTES", std::to_string(store_->FreeBytes())}},
             "selection paused: the disk under store.dir is full: %s%s", why.message().c_str(),
             released ? "; released the store.reserve_bytes reserve so the database can still "
                        "record and evict"
                      : "");
    // Retention now, with the reserve's room: it may free what it can.
    retention_.Tick(*store_, counters_, /*quota_reached=*/true);
  };
  // Release: pairs with the uplink's acquire (Counters::store_reconciled).
  counters_.store_reconciled.store(store_->reconciled(), std::memory_order_release);
  // A start on a full disk (the store opened unreconciled, or reconciled
  // with the reserve's room), or one with no room for the reserve:
  // selection waits until the store is reconciled and the reserve held.
  if (!store_->reconciled()) {
    pause(Unavailable("the store could not reconcile at start (" +
                      (store_->reconcile_report().notes.empty()
                           ? std::string("disk full")
                           : store_->reconcile_report().notes.back()) +
                      ")"),
          /*disk=*/true);
  } else if (store_->reserve_bytes() > 0 && !store_->reserve_held()) {
    pause(
        Unavailable("no room for store.reserve_bytes = " + std::to_string(store_->reserve_bytes()) +
                    " (" + std::to_string(store_->FreeBytes()) + " bytes free)"),
        /*disk=*/true);
  }
  while (true) {
    Beat(kSpool);
    retention_.Tick(*store_, counters_, /*quota_reached=*/false);
    // The FL-MMD reference, handed over once: saved, or retried every 10 s
    // until it is (a full disk must not lose it for good; issue 21). The
    // warning is logged once, the success after a failure too.
    if (reference_ready_.exchange(false, std::memory_order_acquire)) reference_unsaved = true;
    if (reference_unsaved && Clock::now() >= next_reference_try) {
      Status s = store_->SaveReference(backbone_.dim(), reference_rows_);
      if (s.ok()) {
        reference_unsaved = false;
        if (reference_failures > 0)
          Log(kNotice, "saved the FL-MMD reference after %d failed tries", reference_failures);
      } else {
        if (reference_failures++ == 0)
          Log(kWarning, "could not save the FL-MMD reference (retrying every 10 s): %s",
              s.message().c_str());
        next_reference_try = Clock::now() + std::chrono::seconds(10);
      }
    }
    if (counters_.selection_paused.load(std::memory_order_relaxed)) {
      const auto now = Clock::now();
      if (ResumeAllowed(refused_bytes)) {
        counters_.selection_paused.store(false, std::memory_order_relaxed);
        counters_.disk_full.store(false, std::memory_order_relaxed);
        refused_bytes = 0;
        auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now - paused_since).count();
        counters_.selection_paused_ms.fetch_add(static_cast<std::uint64_t>(ms),
                                                std::memory_order_relaxed);
        LogEvent(kNotice, kMsgSpoolSpaceBack,
                 {{"FRAMESCOPE_FRAMES_LOST", std::to_string(lost_in_episode)}},
                 "selection resumed after %lld ms (%llu selected frames not stored meanwhile)",
                 static_cast<long long>(ms), static_cast<unsigned long long>(lost_in_episode));
      }
    }
    auto item = to_spool_.TryPop();
    if (!item) {
      // acquire: pairs with the valuation thread's release store; all its
      // pushes happen before, so one more TryPop sees the last of them.
      if (!valuation_done_.load(std::memory_order_acquire)) {
        to_spool_notify_.Wait(kWaitSlice, [this] {
          return !to_spool_.EmptyApprox() || valuation_done_.load(std::memory_order_acquire);
        });
        continue;
      }
      item = to_spool_.TryPop();
      if (!item) break;
    }
    {
      std::span<const std::uint8_t> bytes(jpegs_[item->buffer].data(), item->bytes);
      // Paused for the disk: not even tried, since the free space is the
      // released reserve's, the database's (ResumeAllowed ends this).
      const bool disk_full = counters_.disk_full.load(std::memory_order_relaxed);
      auto id = disk_full ? Result<std::int64_t>(Unavailable("the disk under store.dir is full"))
                          : store_->AddSelected(item->record, bytes);
      if (!disk_full && !id.ok() && id.status().code() == Code::kUnavailable) {
        // Retention may make room now (it also runs whenever the spool is
        // past its high-water mark, so this is rare): one more try.
        retention_.Tick(*store_, counters_, /*quota_reached=*/true);
        id = store_->AddSelected(item->record, bytes);
      }
      if (id.ok()) {
        counters_.frames_selected.fetch_add(1, std::memory_order_relaxed);
        counters_.spool_bytes.store(store_->spool_bytes(), std::memory_order_relaxed);
        const std::int64_t durable_ns = NowNs();
        const auto latency = static_cast<std::uint64_t>(durable_ns - item->scored_ns);
        counters_.score_to_durable_ns_sum.fetch_add(latency, std::memory_order_relaxed);
        StoreMax(counters_.score_to_durable_ns_max, latency);
        counters_.score_to_durable.Observe(latency);
        // Includes the time the selector held the frame (block-topk waits
        // for the end of its block): what an operator waits for.
        const auto end_to_end = static_cast<std::uint64_t>(durable_ns - item->captured_ns);
        counters_.capture_to_durable_ns_sum.fetch_add(end_to_end, std::memory_order_relaxed);
        StoreMax(counters_.capture_to_durable_ns_max, end_to_end);
        counters_.capture_to_durable.Observe(end_to_end);
        LogEvent(kInfo, kMsgFrameSelected,
                 {{"FRAMESCOPE_SEQ", std::to_string(item->record.seq)},
                  {"FRAMESCOPE_VALUE", std::to_string(item->record.value)},
                  {"FRAMESCOPE_BYTES", std::to_string(item->bytes)}},
                 "selected seq %llu value %.6g (%u bytes)",
                 static_cast<unsigned long long>(item->record.seq), item->record.value,
                 item->bytes);
        if (on_stored_) on_stored_();
        // Its row met the full disk and went into the reserve's room.
        if (store_->last_refusal() == store::Refusal::kDiskFull)
          pause(Unavailable("recording seq " + std::to_string(item->record.seq) +
                            " met a full disk; it was recorded in the room of the reserve"),
                /*disk=*/true);
      } else if (id.status().code() == Code::kUnavailable) {
        refused_bytes = std::max<std::uint64_t>(refused_bytes, item->bytes);
        pause(retention_.shortfall().empty()
                  ? id.status()
                  : Status(id.status().code(),
                           id.status().message() + "; retention: " + retention_.shortfall()),
              disk_full || store_->last_refusal() == store::Refusal::kDiskFull);
        ++lost_in_episode;
        counters_.frames_lost_to_pause.fetch_add(1, std::memory_order_relaxed);
      } else {
        Fail(id.status());
      }
      // Cannot fail: the ring holds every buffer there is.
      [[maybe_unused]] bool back = spool_returns_.TryPush(item->buffer);
    }
  }
  if (counters_.selection_paused.load(std::memory_order_relaxed)) {
    auto ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - paused_since).count();
    counters_.selection_paused_ms.fetch_add(static_cast<std::uint64_t>(ms),
                                            std::memory_order_relaxed);
  }
  retention_.RefreshCounts(*store_, counters_);  // the exit's textfile counts every frame
  // release: pairs with Finished()'s acquire load in the main thread.
  spool_done_.store(true, std::memory_order_release);
}

}  // namespace framescope::daemon
