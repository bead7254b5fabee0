// The uplink's view of the store: frames waiting for labels, and the labels
// and upload records that come back (schema: docs/store-schema.md).
//
// State machine of a frame: pending --Claim--> uploading --Finish--> labeled
// (labels written) | pending (try again) | failed (permanently rejected, with
// the reason in `note`). Store::Open turns every 'uploading' row back into
// 'pending', so a crash between the POST and Finish re-sends the frame: uploads
// are at-least-once, and since a frame's labels are written only in the
// transaction that makes it 'labeled', a frame is never labelled twice.
//
// Every attempt, successful or not, is one row in `uploads` with the bytes
// that went up and came down, so bandwidth is measured, not estimated.
//
// Ownership: opens its own SQLite connection to a store that Store::Open has
// already created and migrated (WAL lets the spool thread insert while the
// uplink updates; each write waits up to 5 s for the other).
// Thread-safety: one thread (the uplink thread).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "framescope/base/boxes.h"
#include "framescope/base/status.h"

namespace framescope::store {

struct PendingFrame {
  std::int64_t id = 0;
  std::string jpeg_path;  // absolute
  std::int64_t jpeg_bytes = 0;
  std::int64_t attempts = 0;  // including this one
};

// An oracle's label: a box in the original image's pixels (base/boxes.h).
using Label = Box;

// One POST (or one attempt that never got an answer).
struct UploadRecord {
  std::int64_t started_at_ms = 0;  // wall clock, Unix milliseconds
  std::int64_t bytes_up = 0;       // request bytes handed to the connection
  std::int64_t bytes_down = 0;     // response bytes received
  std::int64_t latency_ms = 0;
  int http_status = 0;  // 0: no HTTP response (connect failure, timeout, TLS)
  std::string model_version;
  std::string error;  // empty when every frame was labelled
};

enum class Outcome { kLabeled, kRetry, kRejected };

struct FrameOutcome {
  std::int64_t id = 0;
  Outcome outcome = Outcome::kRetry;
  std::vector<Label> labels;  // kLabeled
  std::string reason;         // kRejected: kept in frames.note
};

struct UplinkTotals {
  // Every upload attempt since the store was made, folded rows included.
  std::int64_t uploads = 0, bytes_up = 0, bytes_down = 0;
  std::int64_t pending = 0, uploading = 0, labeled = 0, failed = 0;
};

class UploadQueue {
 public:
  // Upload attempts kept as rows in `uploads`, newest first (about 100
  // bytes each: 10,000 is about 1 MB, weeks of a vehicle's uploads). Older
  // rows are folded into `upload_totals`, so Totals() still counts every
  // attempt ever made (docs/store-schema.md, "What stays bounded").
  static constexpr std::int64_t kUploadHistoryRows = 10000;
  // Folding runs on every kFoldEvery-th upload: `uploads` holds at most
  // history_rows + kFoldEvery - 1 rows.
  static constexpr std::int64_t kFoldEvery = 64;

  // `dir` is store.dir. Fails if the database is missing or not at
  // Store::kSchemaVersion (Store::Open must run first).
  static Result<std::unique_ptr<UploadQueue>> Open(const std::string& dir,
                                                   std::int64_t history_rows = kUploadHistoryRows);
  ~UploadQueue();
  UploadQueue(const UploadQueue&) = delete;
  UploadQueue& operator=(const UploadQueue&) = delete;

  // Claims up to `max_frames` pending frames, oldest first: they become
  // 'uploading' and their attempt count goes up by one.
  Result<std::vector<PendingFrame>> Claim(std::size_t max_frames);

  // Records one attempt and the outcome of every frame it claimed, in one
  // transaction. A frame that is no longer 'uploading' is left alone (so a
  // repeated Finish changes nothing). Returns the upload's row id.
  Result<std::int64_t> Finish(const UploadRecord& upload, std::span<const FrameOutcome> frames);

  // Claim or Finish found the disk full (kUnavailable): gives the disk
  // reserve's space to the database (Store::ReleaseReserve, from this
  // thread). True if this call removed it.
  bool ReleaseReserve();

  // How many frames are 'pending' (an indexed count).
  Result<std::int64_t> CountPending();
  Result<UplinkTotals> Totals();
  // The labels of one frame (tests and tools).
  Result<std::vector<Label>> LabelsOf(std::int64_t frame_id);

 private:
  class Impl;
  explicit UploadQueue(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace framescope::store
