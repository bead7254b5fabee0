// The on-disk spool of selected JPEGs and the SQLite database that records
// them (schema: docs/store-schema.md, a public contract).
//
// Durability: AddSelected writes the JPEG to a temporary name, fsyncs it,
// renames it into place, fsyncs the directory, and only then inserts the
// row (state 'pending') in one transaction, with synchronous = FULL in WAL
// mode. A frame counts as selected once AddSelected returned ok; kill -9 or
// power loss at any moment leaves either nothing or a complete file, with or
// without its row; Open repairs the latter (see Reconcile).
//
// Errors: kUnavailable means "try again later" (disk full, quota reached):
// the caller pauses selection. Anything else at Open is fatal.
//
// Thread-safety: one thread uses a Store (the spool thread); other threads
// read the counters through the values the pipeline copies out.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/config.h"

namespace framescope::store {

struct FrameRecord {
  std::uint64_t segment = 0;
  std::uint64_t seq = 0;
  std::int64_t captured_at_ms = 0;  // wall clock, Unix milliseconds
  double value = 0, tntk = 0, mmd = 0, dynamics = 0, w_s = 1;
};

// A selected frame's place in the labelling round trip (the frames table's
// state column, docs/store-schema.md).
enum class FrameState { kPending, kUploading, kLabeled, kFailed };
// "pending", "uploading", "labeled", "failed": as the database spells them.
const char* FrameStateName(FrameState s);
std::optional<FrameState> ParseFrameState(std::string_view name);

struct StoredFrame {
  std::int64_t id = 0;
  FrameRecord record;
  FrameState state = FrameState::kPending;
  std::string jpeg_path;  // relative to store.dir
  std::int64_t jpeg_bytes = 0;
};

// What Open found and repaired; every repair is also a line in `notes`.
struct ReconcileReport {
  std::uint64_t rows_without_file = 0;  // marked 'failed', kept
  std::uint64_t files_adopted = 0;      // complete JPEGs without a row: recorded 'pending'
  std::uint64_t files_quarantined = 0;  // unreadable or not JPEG: moved to quarantine/, not deleted
  std::uint64_t temp_files_removed = 0;  // never renamed into place: never counted
  std::uint64_t uploads_requeued = 0;    // 'uploading' at start: back to 'pending'
  std::uint64_t evictions_finished = 0;  // rows left 'evicting' by a crash: file and row gone
  std::vector<std::string> notes;
};

// Why AddSelected last refused a frame (kUnavailable).
enum class Refusal { kNone, kQuota, kDiskFull };

// What retention keeps a labelled frame for (docs/store-schema.md,
// "Lifecycle"); kNone frames may be evicted.
enum class Keep { kNone, kValidation, kReplay };

// A labelled frame as retention sees it.
struct SpoolFrame {
  std::int64_t id = 0;
  std::int64_t upload_id = 0;
  std::int64_t phase = 0;  // the learning phase that covered it; 0: the open phase
  std::int64_t captured_at_ms = 0;
  std::int64_t jpeg_bytes = 0;
  double value = 0;  // 0 for an adopted file (no scores)
  Keep keep = Keep::kNone;
};

// A closed learning phase once retention has marked its frames: labels of
// uploads in (after_upload_id, last_upload_id]. Marked once, never again.
struct PhaseRecord {
  std::int64_t number = 0;  // 1-based
  std::int64_t after_upload_id = 0;
  std::int64_t last_upload_id = 0;
  // The most replay frames retention may keep for it: lowered, for good,
  // when the budget released some; empty while none was released.
  std::optional<std::int64_t> replay_cap;
};

struct EvictionReport {
  std::uint64_t frames = 0;
  std::uint64_t bytes = 0;
};

// Frames by state, and what retention holds (one indexed pass).
struct SpoolCounts {
  std::int64_t pending = 0, uploading = 0, labeled = 0, failed = 0;
  std::int64_t retained_frames = 0, retained_bytes = 0;  // labelled with a Keep
  std::int64_t oldest_pending_at_ms = 0;                 // captured_at; 0: none pending
};

// The valuation's running kernel statistics (valuation/temporal_scorer.h,
// KernelStatistics), saved so that a restart does not settle again.
// `feature` names the kernel feature they were gathered in (the caller
// compares it before using them); one row, each save replaces it.
struct SavedStatistics {
  std::string feature;
  std::int64_t saved_at_ms = 0;  // wall clock, ms since the epoch
  std::uint64_t frames = 0;
  std::vector<double> mean, var;
};

// The saved FL-MMD reference of the store in `dir`, read over a connection
// of its own (any thread, while a Store is open elsewhere): its width and
// rows. kNotFound when none is saved yet.
Status ReadSavedReference(const std::string& dir, std::size_t& dim, std::vector<double>& rows);

class Store {
 public:
  // Creates store.dir (and spool/) if needed, opens or creates the
  // database, migrates it to the current schema, and reconciles. On a full
  // disk it releases the reserve (below) to do so; if the disk is still
  // full, the store opens unreconciled (reconciled() false: it adds no
  // frame, retention must not run) until FinishReconcile succeeds.
  // Otherwise it holds the reserve if the disk has room.
  static Result<std::unique_ptr<Store>> Open(const config::StoreConfig& config);
  bool reconciled() const { return reconciled_; }
  // Reconciles a store opened on a full disk; Ok at once if reconciled.
  // kUnavailable while the disk is still full. reconcile_report() is then
  // this reconcile's.
  Status FinishReconcile();
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // Stores one selected frame durably; returns its row id. kUnavailable when
  // the quota or the disk is full, or the disk reserve is not held (nothing
  // was written that counts); which one, last_refusal() says. A row that
  // meets a full disk is recorded in the reserve's room: the result is ok
  // and last_refusal() is kDiskFull, so the caller pauses all the same.
  Result<std::int64_t> AddSelected(const FrameRecord& record, std::span<const std::uint8_t> jpeg);
  Refusal last_refusal() const { return last_refusal_; }

  // ---- The disk reserve (disk_reserve.h, docs/store-schema.md "A full
  // disk"): store.reserve_bytes held back in store.dir so that a full disk
  // still lets the database record, reconcile and evict.

  // Holds the reserve if the disk has room for it and 1 MiB; true if held.
  bool HoldReserve();
  // Gives its space to the database; true if this call removed it.
  bool ReleaseReserve();
  // Whether the file is there now (the uplink may have released it).
  bool reserve_held() const;
  std::int64_t reserve_bytes() const { return reserve_bytes_; }
  // Live on reload, from the next HoldReserve.
  void set_reserve_bytes(std::int64_t bytes) { reserve_bytes_ = bytes; }
  // Bytes free to the daemon on store.dir's filesystem (-1: unknown).
  std::int64_t FreeBytes() const;

  // The FL-MMD reservoir, saved once frozen so a restart reuses it.
  Status SaveReference(std::size_t dim, const std::vector<double>& rows);
  // Empty rows when none is saved (or it was saved for another width).
  Status LoadReference(std::size_t dim, std::vector<double>& rows);

  // The kernel statistics (statistics_row.cpp). Load: kNotFound when none
  // is saved, kCorrupt when the row's blobs do not match its width.
  Status SaveStatistics(const SavedStatistics& statistics);
  Result<SavedStatistics> LoadStatistics();

  // ---- Lifecycle (lifecycle.cpp): what retention reads and changes.

  // Labelled frames labelled by uploads in (after_upload_id, up_to_upload_id],
  // oldest first.
  Result<std::vector<SpoolFrame>> Labeled(std::int64_t after_upload_id,
                                          std::int64_t up_to_upload_id);
  // The labelled frames of closed phase `phase` (1-based; the `phase`
  // column, model_registry.h "Phases"), oldest first.
  Result<std::vector<SpoolFrame>> PhaseFrames(std::int64_t phase);
  // The learning phases' cut-offs: every model version's last_upload_id
  // above 0, ascending (model_registry.h, "Phases").
  Result<std::vector<std::int64_t>> PhaseCuts();
  Result<std::vector<PhaseRecord>> MarkedPhases();  // by number
  // Records `phase` as marked and sets every mark, in one transaction.
  Status MarkPhase(const PhaseRecord& phase, std::span<const std::pair<std::int64_t, Keep>> marks);
  // Records that phase `number` keeps at most `cap` replay frames from now
  // on (retention released the others for the budget).
  Status CapReplay(std::int64_t number, std::int64_t cap);
  // Changes marks of labelled frames (one transaction).
  Status SetKeep(std::span<const std::pair<std::int64_t, Keep>> marks);
  // Evicts the given frames that are labelled and not kept (any other id is
  // skipped: pending, uploading, failed and kept frames are never evicted
  // here). Crash-safe: the rows are marked `evicting` in one transaction,
  // the files removed and the directory fsynced, then the rows and their
  // labels deleted; Open finishes an eviction a crash interrupted.
  Result<EvictionReport> Evict(std::span<const std::int64_t> ids);
  Result<SpoolCounts> Counts();

  std::uint64_t spool_bytes() const { return spool_bytes_; }
  std::int64_t quota_bytes() const { return quota_bytes_; }
  // Live on reload: the quota applies from the next AddSelected.
  void set_quota_bytes(std::int64_t bytes) { quota_bytes_ = bytes; }
  const ReconcileReport& reconcile_report() const { return report_; }
  const std::string& dir() const { return dir_; }

  // All rows, oldest first (tests and tools; not for the hot path).
  Result<std::vector<StoredFrame>> List();
  static constexpr int kSchemaVersion = 6;

 private:
  class Impl;
  explicit Store(std::unique_ptr<Impl> impl);
  Status Reconcile();
  Status FinishEvictions();  // lifecycle.cpp; the first step of Reconcile
  static Result<std::unique_ptr<Store>> OpenOnce(const config::StoreConfig& config);
  Status CountSpoolRows();  // spool_bytes_ from the rows alone, read-only
  std::unique_ptr<Impl> impl_;
  std::string dir_;
  std::uint64_t spool_bytes_ = 0;
  std::int64_t quota_bytes_ = 0;
  std::int64_t reserve_bytes_ = 0;
  bool reconciled_ = false;
  Refusal last_refusal_ = Refusal::kNone;
  ReconcileReport report_;
};

}  // namespace framescope::store
