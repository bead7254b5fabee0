#include "framescope/pipeline/retention.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <vector>

#include "framescope/journal/log.h"
#include "framescope/journal/message_ids.h"
#include "framescope/learning/replay.h"

namespace framescope::pipeline {

using namespace framescope::journal;  // Log, LogEvent, priorities, message IDs
namespace {

using store::Keep;
using store::SpoolFrame;

constexpr std::size_t kEvictBatch = 64;  // frames per Evict transaction pair
constexpr std::int64_t kNoUpload = std::numeric_limits<std::int64_t>::max();

struct ClosedPhase {
  std::int64_t number = 0;
  std::int64_t after = 0, last = 0;
  std::optional<std::int64_t> replay_cap;  // PhaseRecord::replay_cap
  std::vector<SpoolFrame> frames;          // oldest first
};

// The replay pool each closed phase must keep: 2 (c + 1), c its count at
// retrain P + 1 with a full new phase. Counts of phase i only fall as P
// grows (its weight gamma^(p-i) shrinks against the sum), and rounding adds
// at most one, so the pool covers every later draw (PickReplay's 2 * count).
std::vector<std::size_t> ReplayPools(std::size_t closed, const config::LearningConfig& l) {
  std::vector<std::size_t> pools(closed, 0);
  if (closed == 0 || l.replay_share <= 0) return pools;
  const int cap_new = static_cast<int>(
      std::max(1.0, static_cast<double>(l.max_train_frames) * (1 - l.replay_share)));
  const int total = learning::ReplayTotal(cap_new, l.replay_share);
  const auto counts = learning::ReplayCounts(static_cast<int>(closed) + 1, l.replay_gamma, total);
  for (std::size_t i = 0; i < closed && i < counts.size(); ++i)
    pools[i] = 2 * (static_cast<std::size_t>(counts[i]) + 1);
  return pools;
}

// The replay marks a phase should carry: its top `pool` frames by value
// among those not held out, in PickReplay's order (stable, highest first).
std::vector<std::pair<std::int64_t, Keep>> ReplayChanges(const ClosedPhase& phase,
                                                         std::size_t pool) {
  std::vector<const SpoolFrame*> candidates;
  for (const auto& f : phase.frames)
    if (f.keep != Keep::kValidation) candidates.push_back(&f);
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const SpoolFrame* a, const SpoolFrame* b) { return a->value > b->value; });
  std::vector<std::pair<std::int64_t, Keep>> changes;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const Keep want = k < pool ? Keep::kReplay : Keep::kNone;
    if (candidates[k]->keep != want) changes.emplace_back(candidates[k]->id, want);
  }
  return changes;
}

void Apply(ClosedPhase& phase, const std::vector<std::pair<std::int64_t, Keep>>& changes) {
  std::map<std::int64_t, Keep> by_id(changes.begin(), changes.end());
  for (auto& f : phase.frames)
    if (auto it = by_id.find(f.id); it != by_id.end()) f.keep = it->second;
}

std::int64_t KeptBytes(const std::vector<ClosedPhase>& phases) {
  std::int64_t bytes = 0;
  for (const auto& p : phases)
    for (const auto& f : p.frames)
      if (f.keep != Keep::kNone) bytes += f.jpeg_bytes;
  return bytes;
}

// Releases marks until the kept bytes fit the budget, frame by frame: the
// oldest phase first (the next retrain weighs it least) and, within a
// phase, its replay frames lowest value first, then its validation frames.
// So a tight budget keeps the newest closed phase's validation frames and
// its best replay frames rather than a little of every phase.
Status Release(store::Store& store, std::vector<ClosedPhase>& phases, std::int64_t budget,
               std::int64_t& kept, RetentionOutcome& out) {
  for (auto& p : phases) {
    if (kept <= budget) break;
    std::vector<const SpoolFrame*> replay, validation;
    for (const auto& f : p.frames) {
      if (f.keep == Keep::kReplay) replay.push_back(&f);
      if (f.keep == Keep::kValidation) validation.push_back(&f);
    }
    std::stable_sort(replay.begin(), replay.end(),
                     [](const SpoolFrame* a, const SpoolFrame* b) { return a->value < b->value; });
    std::vector<std::pair<std::int64_t, Keep>> changes;
    std::size_t replay_released = 0;
    for (const auto* group : {&replay, &validation})
      for (const SpoolFrame* f : *group) {
        if (kept <= budget) break;
        changes.emplace_back(f->id, Keep::kNone);
        kept -= f->jpeg_bytes;
        replay_released += group == &replay;
      }
    if (changes.empty()) continue;
    FS_RETURN_IF_ERROR(store.SetKeep(changes));
    // For good: later passes must not mark lower-valued frames in their
    // place, which the next pass would release again.
    if (replay_released > 0) {
      const auto cap = static_cast<std::int64_t>(replay.size() - replay_released);
      FS_RETURN_IF_ERROR(store.CapReplay(p.number, cap));
      p.replay_cap = cap;
    }
    Apply(p, changes);
    ++out.phases_released;
  }
  return Status::Ok();
}

Status EvictInBatches(store::Store& store, const std::vector<std::int64_t>& ids,
                      RetentionOutcome& out) {
  for (std::size_t at = 0; at < ids.size(); at += kEvictBatch) {
    const std::size_t n = std::min(kEvictBatch, ids.size() - at);
    FS_ASSIGN_OR_RETURN(auto r, store.Evict(std::span<const std::int64_t>(ids.data() + at, n)));
    out.evicted_frames += r.frames;
    out.evicted_bytes += r.bytes;
  }
  return Status::Ok();
}

}  // namespace

std::int64_t HighWaterBytes(const config::StoreConfig& s) {
  return static_cast<std::int64_t>(static_cast<double>(s.quota_bytes) * s.retain_high_water);
}

std::int64_t LowWaterBytes(const config::StoreConfig& s) {
  return static_cast<std::int64_t>(static_cast<double>(s.quota_bytes) * s.retain_low_water);
}

Result<RetentionOutcome> RunRetention(store::Store& store, const RetentionPolicy& policy,
                                      std::int64_t now_ms, const RetrainInProgress& retrain) {
  const bool retrain_in_progress = retrain.running;
  RetentionOutcome out;
  const config::LearningConfig& l = policy.learning;
  const bool learning = l.enabled;

  // The closed phases, marked once when first seen.
  std::vector<ClosedPhase> phases;
  std::int64_t open_after = 0;  // the open phase's frames: upload ids above this
  if (learning) {
    FS_ASSIGN_OR_RETURN(auto cuts, store.PhaseCuts());
    auto marked = store.MarkedPhases();
    if (!marked.ok()) return marked.status();
    std::map<std::int64_t, std::optional<std::int64_t>> marked_numbers;  // number -> replay cap
    for (const auto& m : *marked) marked_numbers[m.number] = m.replay_cap;
    std::int64_t after = 0;
    for (std::size_t k = 0; k < cuts.size(); ++k) {
      ClosedPhase p;
      p.number = static_cast<std::int64_t>(k + 1);
      p.after = after;
      p.last = (cuts)[k];
      after = p.last;
      auto frames = store.PhaseFrames(p.number);
      if (!frames.ok()) return frames.status();
      p.frames = std::move(frames).value();
      if (auto it = marked_numbers.find(p.number); it != marked_numbers.end()) {
        p.replay_cap = it->second;
      } else {
        // The same frames BuildTrainingSet holds out of an unmarked phase.
        std::vector<std::pair<std::int64_t, Keep>> marks;
        for (std::size_t i : learning::EvenlySpaced(p.frames.size(), l.validation_share))
          marks.emplace_back(p.frames[i].id, Keep::kValidation);
        FS_RETURN_IF_ERROR(store.MarkPhase({p.number, p.after, p.last, std::nullopt}, marks));
        Apply(p, marks);
        ++out.phases_marked;
      }
      phases.push_back(std::move(p));
    }
    open_after = after;
    const auto pools = ReplayPools(phases.size(), l);
    for (std::size_t k = 0; k < phases.size(); ++k) {
      const std::size_t pool =
          phases[k].replay_cap ? std::min(pools[k], static_cast<std::size_t>(*phases[k].replay_cap))
                               : pools[k];
      const auto changes = ReplayChanges(phases[k], pool);
      // A retrain in progress may be reading any frame marked now: marks
      // are only added meanwhile, never taken away.
      std::vector<std::pair<std::int64_t, Keep>> adds;
      for (const auto& c : changes)
        if (!retrain_in_progress || c.second != Keep::kNone) adds.push_back(c);
      FS_RETURN_IF_ERROR(store.SetKeep(adds));
      Apply(phases[k], adds);
    }
    const auto budget = static_cast<std::int64_t>(static_cast<double>(policy.store.quota_bytes) *
                                                  policy.store.retain_learning_share);
    std::int64_t kept = KeptBytes(phases);
    if (kept > budget && !retrain_in_progress) {
      FS_RETURN_IF_ERROR(Release(store, phases, budget, kept, out));
    }
  } else {
    // Without learning nothing is kept: every labelled frame is one group.
    ClosedPhase all;
    FS_ASSIGN_OR_RETURN(auto frames, store.Labeled(0, kNoUpload));
    all.frames = std::move(frames);
    std::vector<std::pair<std::int64_t, Keep>> clear;
    for (const auto& f : all.frames)
      if (f.keep != Keep::kNone) clear.emplace_back(f.id, Keep::kNone);
    FS_RETURN_IF_ERROR(store.SetKeep(clear));
    Apply(all, clear);
    phases.push_back(std::move(all));
    open_after = kNoUpload;
  }

  // The age limit first: it applies whatever the fill.
  std::set<std::int64_t> gone;
  if (policy.store.retain_max_age_hours > 0) {
    const std::int64_t oldest_ms = now_ms - policy.store.retain_max_age_hours * 3600 * 1000;
    std::vector<std::int64_t> old;
    for (const auto& p : phases)
      for (const auto& f : p.frames)
        if (f.keep == Keep::kNone && f.captured_at_ms < oldest_ms) old.push_back(f.id);
    const std::uint64_t before = out.evicted_frames;
    FS_RETURN_IF_ERROR(EvictInBatches(store, old, out));
    out.evicted_for_age = out.evicted_frames - before;
    gone.insert(old.begin(), old.end());
  }

  // Then the fill: oldest phase first, lowest value first within it.
  const auto high = static_cast<std::uint64_t>(HighWaterBytes(policy.store));
  const auto low = static_cast<std::uint64_t>(LowWaterBytes(policy.store));
  if (store.spool_bytes() > high) {
    std::vector<std::int64_t> order;
    std::vector<std::int64_t> bytes;
    for (const auto& p : phases) {
      std::vector<const SpoolFrame*> c;
      for (const auto& f : p.frames)
        if (f.keep == Keep::kNone && !gone.count(f.id) && f.upload_id <= open_after)
          c.push_back(&f);
      std::stable_sort(c.begin(), c.end(), [](const SpoolFrame* a, const SpoolFrame* b) {
        return a->value < b->value;
      });
      for (const auto* f : c) {
        order.push_back(f->id);
        bytes.push_back(f->jpeg_bytes);
      }
    }
    // Exactly as many as bring the spool to the low-water mark.
    std::uint64_t above = store.spool_bytes() - std::min(store.spool_bytes(), low);
    std::size_t n = 0;
    for (std::uint64_t freed = 0; n < order.size() && freed < above; ++n)
      freed += static_cast<std::uint64_t>(bytes[n]);
    order.resize(n);
    FS_RETURN_IF_ERROR(EvictInBatches(store, order, out));
  }
  // The last resort, so that selection never stops for good: the open
  // phase's labelled frames, lowest value first, when the spool is still
  // above the high-water mark without them (the quota holds fewer frames
  // than a retrain wants). Never while a retrain may be reading them.
  if (learning && store.spool_bytes() > high) {
    const std::int64_t from =
        retrain_in_progress ? std::max(open_after, retrain.reads_up_to_upload) : open_after;
    FS_ASSIGN_OR_RETURN(auto open, store.Labeled(from, kNoUpload));
    std::stable_sort(open.begin(), open.end(),
                     [](const SpoolFrame& a, const SpoolFrame& b) { return a.value < b.value; });
    std::vector<std::int64_t> order;
    const std::uint64_t above = store.spool_bytes() - std::min(store.spool_bytes(), low);
    std::uint64_t freed = 0;
    for (const auto& f : open) {
      if (freed >= above) break;
      order.push_back(f.id);
      freed += static_cast<std::uint64_t>(f.jpeg_bytes);
    }
    const std::uint64_t before = out.evicted_frames;
    FS_RETURN_IF_ERROR(EvictInBatches(store, order, out));
    out.evicted_open_phase = out.evicted_frames - before;
  }
  if (store.spool_bytes() > low) {
    FS_ASSIGN_OR_RETURN(auto counts, store.Counts());
    std::string why;
    if (counts.pending + counts.uploading > 0)
      why = std::to_string(counts.pending + counts.uploading) +
            " frame(s) waiting for labels (the uplink is behind or down)";
    if (learning && counts.labeled > counts.retained_frames) {
      if (!why.empty()) why += "; ";
      why += "labelled frames of the open phase, kept until a retrain covers them";
    }
    if (counts.retained_frames > 0) {
      if (!why.empty()) why += "; ";
      why += std::to_string(counts.retained_frames) + " frame(s) retained for learning (" +
             std::to_string(counts.retained_bytes) + " bytes, store.retain_learning_share)";
    }
    out.short_of_low_water = why.empty() ? "the quota is smaller than what is stored" : why;
  }
  return out;
}

Retention::Retention(RetentionPolicy policy, const std::string& store_dir)
    : policy_(std::move(policy)), training_dir_(store_dir + "/models/training") {}

void Retention::SetStorePolicy(const config::StoreConfig& store, bool learning_runs) {
  std::lock_guard lock(mu_);
  next_store_ = store;
  next_learning_ = learning_runs;
}

void Retention::Tick(store::Store& store, Counters& counters, bool quota_reached) {
  // An unreconciled store (a start on a full disk) may still hold a crash's
  // half-done eviction: nothing is changed before it is reconciled.
  if (!store.reconciled()) {
    if (Clock::now() - last_counts_ >= std::chrono::seconds(1)) RefreshCounts(store, counters);
    return;
  }
  {
    std::lock_guard lock(mu_);
    if (next_store_) {
      policy_.store = *next_store_;
      policy_.learning.enabled = next_learning_;
      next_store_.reset();
      store.set_quota_bytes(policy_.store.quota_bytes);
      store.set_reserve_bytes(policy_.store.reserve_bytes);
      // At the new size now, so that a reserve newly asked for does not
      // read as a full disk (Store::AddSelected refuses without one). A
      // disk without room for it pauses selection until it has.
      store.HoldReserve();
      ran_once_ = false;  // judge the new limits now
    }
  }
  const auto now = Clock::now();
  const bool above = static_cast<std::int64_t>(store.spool_bytes()) > HighWaterBytes(policy_.store);
  const bool retry_due = now - last_pass_ >= (shortfall_.empty() ? Clock::duration::zero()
                                                                 : Clock::duration(kShortRetry));
  if (!ran_once_ || (quota_reached && retry_due) || (above && retry_due) ||
      (policy_.store.retain_max_age_hours > 0 && now - last_pass_ >= kAgeInterval)) {
    Pass(store, counters);
    last_pass_ = now;
    ran_once_ = true;
  }
  if (now - last_counts_ >= std::chrono::seconds(1)) RefreshCounts(store, counters);
}

void Retention::Pass(store::Store& store, Counters& counters) {
  const std::int64_t now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                                  std::chrono::system_clock::now().time_since_epoch())
                                  .count();
  RetrainInProgress retrain;
  retrain.running = ::access((training_dir_ + "/manifest.jsonl").c_str(), F_OK) == 0;
  if (retrain.running) {
    // The learner writes job.json after the manifest; until then, or if it
    // cannot be read, the retrain may read any of the open phase.
    std::ifstream in(training_dir_ + "/job.json");
    const auto job = nlohmann::json::parse(in, nullptr, false);
    if (job.is_object() && job.value("last_upload_id", std::int64_t{0}) > 0)
      retrain.reads_up_to_upload = job["last_upload_id"].get<std::int64_t>();
  }
  const std::uint64_t before = store.spool_bytes();
  auto r = RunRetention(store, policy_, now_ms, retrain);
  if (!r.ok() && r.status().code() == Code::kUnavailable && store.ReleaseReserve()) {
    // A full disk: marks and evictions write first. The reserve is there
    // for this (selection holds it again before it resumes).
    Log(kWarning, "retention: %s; released the store.reserve_bytes reserve to evict",
        r.status().message().c_str());
    r = RunRetention(store, policy_, now_ms, retrain);
  }
  if (!r.ok()) {
    // The spool stays as it is: nothing is lost, selection pauses at the
    // quota as before. Said once per episode.
    if (shortfall_ != r.status().message())
      Log(kWarning, "retention: %s (nothing evicted)", r.status().message().c_str());
    shortfall_ = r.status().message();
    return;
  }
  counters.frames_evicted.fetch_add(r->evicted_frames, std::memory_order_relaxed);
  counters.frames_evicted_open_phase.fetch_add(r->evicted_open_phase, std::memory_order_relaxed);
  counters.evicted_bytes.fetch_add(r->evicted_bytes, std::memory_order_relaxed);
  counters.spool_bytes.store(store.spool_bytes(), std::memory_order_relaxed);
  if (r->phases_marked > 0)
    Log(kInfo, "retention: marked the validation and replay frames of %llu closed phase(s)",
        static_cast<unsigned long long>(r->phases_marked));
  if (r->phases_released > 0)
    Log(kWarning,
        "retention: the learning loop's frames passed store.retain_learning_share of the quota; "
        "released marks of the oldest phases, replay before validation (%llu phase(s))",
        static_cast<unsigned long long>(r->phases_released));
  if (r->evicted_open_phase > 0 && !open_phase_warned_) {
    Log(kWarning,
        "retention: evicted %llu labelled frame(s) no retrain has covered yet: the spool "
        "(store.quota_bytes = %lld) holds fewer frames than learning.min_new_labels and a "
        "retrain need; raise the quota or lower selection's rate",
        static_cast<unsigned long long>(r->evicted_open_phase),
        static_cast<long long>(policy_.store.quota_bytes));
    open_phase_warned_ = true;
  }
  if (r->evicted_frames > 0)
    Log(kInfo,
        "retention: evicted %llu labelled frame(s), %llu bytes (%llu past the age limit); "
        "spool %llu -> %llu bytes of %lld",
        static_cast<unsigned long long>(r->evicted_frames),
        static_cast<unsigned long long>(r->evicted_bytes),
        static_cast<unsigned long long>(r->evicted_for_age),
        static_cast<unsigned long long>(before),
        static_cast<unsigned long long>(store.spool_bytes()),
        static_cast<long long>(policy_.store.quota_bytes));
  const bool above = static_cast<std::int64_t>(store.spool_bytes()) > HighWaterBytes(policy_.store);
  shortfall_ = above ? r->short_of_low_water : "";
  if (above && !shortfall_logged_) {
    LogEvent(kWarning, kMsgRetentionShort, {},
             "retention: the spool stays above store.retain_high_water: %s", shortfall_.c_str());
    shortfall_logged_ = true;
  } else if (!above) {
    shortfall_logged_ = false;
  }
  RefreshCounts(store, counters);
}

void Retention::RefreshCounts(store::Store& store, Counters& counters) {
  last_counts_ = Clock::now();
  auto c = store.Counts();
  if (!c.ok()) return;  // a statistic: the next refresh tries again
  counters.frames_pending.store(static_cast<std::uint64_t>(c->pending + c->uploading),
                                std::memory_order_relaxed);
  counters.oldest_pending_at_ms.store(c->oldest_pending_at_ms, std::memory_order_relaxed);
  counters.frames_retained.store(static_cast<std::uint64_t>(c->retained_frames),
                                 std::memory_order_relaxed);
  counters.retained_bytes.store(static_cast<std::uint64_t>(c->retained_bytes),
                                std::memory_order_relaxed);
  counters.reserve_held.store(store.reserve_held(), std::memory_order_relaxed);
}

}  // namespace framescope::pipeline
