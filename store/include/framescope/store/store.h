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
#include <span>
#include <string>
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

struct StoredFrame {
  std::int64_t id = 0;
  FrameRecord record;
  std::string state;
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
  std::vector<std::string> notes;
};

// The saved FL-MMD reference of the store in `dir`, read over a connection
// of its own (any thread, while a Store is open elsewhere): its width and
// rows. kNotFound when none is saved yet.
Status ReadSavedReference(const std::string& dir, std::size_t& dim, std::vector<double>& rows);

class Store {
 public:
  // Creates store.dir (and spool/) if needed, opens or creates the
  // database, migrates it to the current schema, and reconciles.
  static Result<std::unique_ptr<Store>> Open(const config::StoreConfig& config);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // Stores one selected frame durably; returns its row id. kUnavailable when
  // the quota or the disk is full (nothing was written that counts).
  Result<std::int64_t> AddSelected(const FrameRecord& record, std::span<const std::uint8_t> jpeg);

  // The FL-MMD reservoir, saved once frozen so a restart reuses it.
  Status SaveReference(std::size_t dim, const std::vector<double>& rows);
  // Empty rows when none is saved (or it was saved for another width).
  Status LoadReference(std::size_t dim, std::vector<double>& rows);

  std::uint64_t spool_bytes() const { return spool_bytes_; }
  std::int64_t quota_bytes() const { return quota_bytes_; }
  const ReconcileReport& reconcile_report() const { return report_; }
  const std::string& dir() const { return dir_; }

  // All rows, oldest first (tests and tools; not for the hot path).
  Result<std::vector<StoredFrame>> List();
  static constexpr int kSchemaVersion = 3;

 private:
  class Impl;
  explicit Store(std::unique_ptr<Impl> impl);
  Status Reconcile();
  std::unique_ptr<Impl> impl_;
  std::string dir_;
  std::uint64_t spool_bytes_ = 0;
  std::int64_t quota_bytes_ = 0;
  ReconcileReport report_;
};

}  // namespace framescope::store
