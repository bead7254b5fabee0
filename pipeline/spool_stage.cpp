#include "spool_stage.h"

#include <algorithm>

#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"

namespace framescope::pipeline::internal {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs

SpoolStage::SpoolStage(StageLinks& links, std::unique_ptr<store::Store> store,
                       std::size_t reference_dim)
    : links_(links),
      reference_dim_(reference_dim),
      store_(std::move(store)),
      retention_({links.config.store, links.config.learning}, links.config.store.dir) {}

bool SpoolStage::ResumeAllowed(std::uint64_t next_bytes) {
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
    links_.counters.store_reconciled.store(true, std::memory_order_release);
  }
  // The disk: the reserve first (selection must never eat the space the
  // database needs on a full disk), then room for the frame.
  if (store_->reserve_bytes() > 0 && !store_->HoldReserve()) return false;
  links_.counters.reserve_held.store(store_->reserve_held(), std::memory_order_relaxed);
  return store_->FreeBytes() >= static_cast<std::int64_t>(next_bytes) + kResumeMarginBytes;
}

// Once per episode. A full disk gives the reserve to the database at once:
// retention's marks and evictions, the uplink's labels and the counts must
// still be written (docs/store-schema.md, "A full disk").
void SpoolStage::Pause(const Status& why, bool disk) {
  Counters& c = links_.counters;
  if (c.selection_paused.exchange(true, std::memory_order_relaxed)) return;
  paused_since_ = Clock::now();
  lost_in_episode_ = 0;
  c.disk_full.store(disk, std::memory_order_relaxed);
  if (!disk) {
    LogEvent(kWarning, kMsgSpoolQuotaReached, {}, "selection paused: %s", why.message().c_str());
    return;
  }
  // The store may have released it already, to record the frame whose row
  // met the full disk (Store::AddSelected); the gauge, refreshed from the
  // file every second, still says it was held. A start without room for it
  // released nothing.
  const bool released = store_->ReleaseReserve() || c.reserve_held.load(std::memory_order_relaxed);
  c.reserve_held.store(false, std::memory_order_relaxed);
  LogEvent(kWarning, kMsgDiskFull, {{"FRAMESCOPE_FREE_BYTES", std::to_string(store_->FreeBytes())}},
           "selection paused: the disk under store.dir is full: %s%s", why.message().c_str(),
           released ? "; released the store.reserve_bytes reserve so the database can still "
                      "record and evict"
                    : "");
  // Retention now, with the reserve's room: it may free what it can.
  retention_.Tick(*store_, c, /*quota_reached=*/true);
}

void SpoolStage::TryResume() {
  Counters& c = links_.counters;
  if (!c.selection_paused.load(std::memory_order_relaxed) || !ResumeAllowed(refused_bytes_)) return;
  c.selection_paused.store(false, std::memory_order_relaxed);
  c.disk_full.store(false, std::memory_order_relaxed);
  refused_bytes_ = 0;
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - paused_since_).count();
  c.selection_paused_ms.fetch_add(static_cast<std::uint64_t>(ms), std::memory_order_relaxed);
  LogEvent(kNotice, kMsgSpoolSpaceBack,
           {{"FRAMESCOPE_FRAMES_LOST", std::to_string(lost_in_episode_)}},
           "selection resumed after %lld ms (%llu selected frames not stored meanwhile)",
           static_cast<long long>(ms), static_cast<unsigned long long>(lost_in_episode_));
}

// The FL-MMD reference, handed over once: saved, or retried every 10 s until
// it is (a full disk must not lose it for good). The warning is logged
// once, the success after a failure too.
void SpoolStage::SaveReference() {
  // acquire: pairs with the valuation stage's release store after it wrote
  // reference_rows.
  if (links_.reference_ready.exchange(false, std::memory_order_acquire)) reference_unsaved_ = true;
  if (!reference_unsaved_ || Clock::now() < next_reference_try_) return;
  Status s = store_->SaveReference(reference_dim_, links_.reference_rows);
  if (s.ok()) {
    reference_unsaved_ = false;
    if (reference_failures_ > 0)
      Log(kNotice, "saved the FL-MMD reference after %d failed tries", reference_failures_);
    return;
  }
  if (reference_failures_++ == 0)
    Log(kWarning, "could not save the FL-MMD reference (retrying every 10 s): %s",
        s.message().c_str());
  next_reference_try_ = Clock::now() + std::chrono::seconds(10);
}

void SpoolStage::SaveStatistics() {
  {
    std::lock_guard<std::mutex> lock(links_.statistics_mu);
    if (!links_.statistics_fresh) return;
    links_.statistics_fresh = false;
    statistics_.feature = links_.statistics.feature;
    statistics_.saved_at_ms = links_.statistics.saved_at_ms;
    statistics_.frames = links_.statistics.frames;
    statistics_.mean.assign(links_.statistics.mean.begin(), links_.statistics.mean.end());
    statistics_.var.assign(links_.statistics.var.begin(), links_.statistics.var.end());
  }
  Status s = store_->SaveStatistics(statistics_);
  if (s.ok()) {
    if (statistics_failures_ > 0)
      Log(kNotice, "saved the kernel statistics after %d failed tries", statistics_failures_);
    statistics_failures_ = 0;
    return;
  }
  if (statistics_failures_++ == 0)
    Log(kWarning, "could not save the kernel statistics (trying again with the next): %s",
        s.message().c_str());
}

void SpoolStage::CountDurable(const SpoolItem& item) {
  Counters& c = links_.counters;
  c.frames_selected.fetch_add(1, std::memory_order_relaxed);
  c.spool_bytes.store(store_->spool_bytes(), std::memory_order_relaxed);
  const std::int64_t durable_ns = NowNs();
  const auto latency = static_cast<std::uint64_t>(durable_ns - item.scored_ns);
  c.score_to_durable_ns_sum.fetch_add(latency, std::memory_order_relaxed);
  StoreMax(c.score_to_durable_ns_max, latency);
  c.score_to_durable.Observe(latency);
  // Includes the time the selector held the frame (block-topk waits for the
  // end of its block): what an operator waits for.
  const auto end_to_end = static_cast<std::uint64_t>(durable_ns - item.captured_ns);
  c.capture_to_durable_ns_sum.fetch_add(end_to_end, std::memory_order_relaxed);
  StoreMax(c.capture_to_durable_ns_max, end_to_end);
  c.capture_to_durable.Observe(end_to_end);
}

void SpoolStage::Keep(const SpoolItem& item) {
  Counters& c = links_.counters;
  std::span<const std::uint8_t> bytes(links_.jpegs[item.buffer].data(), item.bytes);
  // Paused for the disk: not even tried, since the free space is the
  // released reserve's, the database's (ResumeAllowed ends this).
  const bool disk_full = c.disk_full.load(std::memory_order_relaxed);
  auto id = disk_full ? Result<std::int64_t>(Unavailable("the disk under store.dir is full"))
                      : store_->AddSelected(item.record, bytes);
  if (!disk_full && !id.ok() && id.status().code() == Code::kUnavailable) {
    // Retention may make room now (it also runs whenever the spool is past
    // its high-water mark, so this is rare): one more try.
    retention_.Tick(*store_, c, /*quota_reached=*/true);
    id = store_->AddSelected(item.record, bytes);
  }
  if (id.ok()) {
    CountDurable(item);
    LogEvent(kInfo, kMsgFrameSelected,
             {{"FRAMESCOPE_SEQ", std::to_string(item.record.seq)},
              {"FRAMESCOPE_VALUE", std::to_string(item.record.value)},
              {"FRAMESCOPE_BYTES", std::to_string(item.bytes)}},
             "selected seq %llu value %.6g (%u bytes)",
             static_cast<unsigned long long>(item.record.seq), item.record.value, item.bytes);
    if (on_stored_) on_stored_();
    // Its row met the full disk and went into the reserve's room.
    if (store_->last_refusal() == store::Refusal::kDiskFull)
      Pause(Unavailable("recording seq " + std::to_string(item.record.seq) +
                        " met a full disk; it was recorded in the room of the reserve"),
            /*disk=*/true);
  } else if (id.status().code() == Code::kUnavailable) {
    refused_bytes_ = std::max<std::uint64_t>(refused_bytes_, item.bytes);
    Pause(retention_.shortfall().empty()
              ? id.status()
              : Status(id.status().code(),
                       id.status().message() + "; retention: " + retention_.shortfall()),
          disk_full || store_->last_refusal() == store::Refusal::kDiskFull);
    ++lost_in_episode_;
    c.frames_lost_to_pause.fetch_add(1, std::memory_order_relaxed);
  } else {
    links_.Fail(id.status());
  }
}

void SpoolStage::Run() {
  Counters& c = links_.counters;
  c.spool_bytes.store(store_->spool_bytes(), std::memory_order_relaxed);
  c.reserve_held.store(store_->reserve_held(), std::memory_order_relaxed);
  // Release: pairs with the uplink's acquire (Counters::store_reconciled).
  c.store_reconciled.store(store_->reconciled(), std::memory_order_release);
  // A start on a full disk (the store opened unreconciled, or reconciled
  // with the reserve's room), or one with no room for the reserve:
  // selection waits until the store is reconciled and the reserve held.
  if (!store_->reconciled()) {
    Pause(Unavailable("the store could not reconcile at start (" +
                      (store_->reconcile_report().notes.empty()
                           ? std::string("disk full")
                           : store_->reconcile_report().notes.back()) +
                      ")"),
          /*disk=*/true);
  } else if (store_->reserve_bytes() > 0 && !store_->reserve_held()) {
    Pause(
        Unavailable("no room for store.reserve_bytes = " + std::to_string(store_->reserve_bytes()) +
                    " (" + std::to_string(store_->FreeBytes()) + " bytes free)"),
        /*disk=*/true);
  }
  while (true) {
    links_.Beat(Stage::kSpool);
    retention_.Tick(*store_, c, /*quota_reached=*/false);
    SaveReference();
    SaveStatistics();
    TryResume();
    auto item = links_.to_spool.TryPop();
    if (!item) {
      // acquire: pairs with the valuation stage's release store; all its
      // pushes happen before, so one more TryPop sees the last of them.
      if (!links_.valuation_done.load(std::memory_order_acquire)) {
        links_.to_spool_notify.Wait(kWaitSlice, [this] {
          return !links_.to_spool.EmptyApprox() ||
                 links_.valuation_done.load(std::memory_order_acquire);
        });
        continue;
      }
      item = links_.to_spool.TryPop();
      if (!item) break;
    }
    Keep(*item);
    // Cannot fail: the ring holds every buffer there is.
    [[maybe_unused]] bool back = links_.spool_returns.TryPush(item->buffer);
  }
  if (c.selection_paused.load(std::memory_order_relaxed)) {
    const auto ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - paused_since_).count();
    c.selection_paused_ms.fetch_add(static_cast<std::uint64_t>(ms), std::memory_order_relaxed);
  }
  SaveStatistics();  // the valuation stage's last, handed over before valuation_done
  retention_.RefreshCounts(*store_, c);  // the exit's textfile counts every frame
  // release: pairs with Finished()'s acquire load in the owner's thread.
  links_.spool_done.store(true, std::memory_order_release);
}

}  // namespace framescope::pipeline::internal
