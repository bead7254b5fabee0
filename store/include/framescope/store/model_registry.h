// The learning thread's view of the store (schema: docs/store-schema.md,
// version 3): the model versions and the labelled frames they learn from.
//
// A model version is a directory store.dir/models/<version>/ (head.json,
// metrics, whatever the trainer left) and one row in `models`. Its state:
//   candidate --Promote--> active --(another Promote or a Rollback)--> retired
//   candidate --Reject--> rejected (kept for inspection)
//   retired or rejected --Rollback--> active
// At most one version is active (a unique partial index enforces it), and
// every change of the active version is one transaction.
//
// Phases: a retrain covers the labels of every upload up to its
// `last_upload_id` (a cut); the frames of phase p are those labelled by
// uploads after phase p-1's cut and up to phase p's. Phase 1 starts at
// upload 0. Add records the phase in each covered frame's `phase` column
// (docs/store-schema.md, "Schema version 5"); the frames labelled after
// the last cut are the open phase, whose column is NULL.
//
// Ownership: opens its own SQLite connection to a store that Store::Open
// has already created and migrated, as UploadQueue does.
// Thread-safety: one thread (the learning thread, or a tool).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/store/store.h"
#include "framescope/store/upload_queue.h"

namespace framescope::store {

enum class ModelState { kCandidate, kActive, kRejected, kRetired };
const char* ModelStateName(ModelState s);

struct ModelRecord {
  std::int64_t version = 0;        // assigned by Add
  std::int64_t created_at_ms = 0;  // wall clock, Unix milliseconds
  ModelState state = ModelState::kCandidate;
  std::int64_t parent = 0;  // the version it was warm-started from; 0: none
  std::int64_t phase = 0;
  std::string dir;  // relative to store.dir
  std::int64_t last_upload_id = 0;
  std::int64_t train_frames = 0, replay_frames = 0, validation_frames = 0;
  std::optional<double> map50, parent_map50;  // on the validation set
  std::string metrics;                        // JSON: per-class AP of both, the decision
  std::string note;
};

struct LabeledFrame {
  std::int64_t id = 0;
  std::string jpeg_path;  // absolute
  double value = 0;
  std::int64_t upload_id = 0;
  std::int64_t phase = 0;   // the learning phase that covered it; 0: the open phase
  Keep keep = Keep::kNone;  // retention's mark (store.h)
  std::vector<Label> labels;
};

class ModelRegistry {
 public:
  // `dir` is store.dir. Fails if the database is missing or not at
  // Store::kSchemaVersion.
  static Result<std::unique_ptr<ModelRegistry>> Open(const std::string& dir);
  ~ModelRegistry();
  ModelRegistry(const ModelRegistry&) = delete;
  ModelRegistry& operator=(const ModelRegistry&) = delete;

  // Records a version (its state as given, normally kCandidate; kActive is
  // refused: use Promote) and, in the same transaction, closes the phase
  // its last_upload_id cuts: the labelled frames up to it get their phase.
  // A version's last_upload_id is at least every earlier version's (the
  // learner takes the newest labels). Returns the new version number.
  Result<std::int64_t> Add(const ModelRecord& record);
  // `version` becomes active; the active one, if any, becomes retired.
  // REQUIRES: version is a candidate. kNotFound / kInvalidArgument otherwise.
  Status Promote(std::int64_t version, const std::string& note = "");
  Status Reject(std::int64_t version, const std::string& note);
  // A retired or rejected version becomes active again; the active one is
  // retired. Rolling back to the active version is an error that says so.
  Status Rollback(std::int64_t version, const std::string& note);

  Result<std::vector<ModelRecord>> List();  // oldest first
  Result<std::optional<ModelRecord>> Active();
  // The highest last_upload_id of any version (candidates and rejected
  // ones included: their labels were offered to a retrain); 0 when none.
  Result<std::int64_t> LastCoveredUpload();

  // Labelled frames whose upload id is in (after_upload_id, up_to_upload_id],
  // oldest first, with their labels (not those being evicted).
  Result<std::vector<LabeledFrame>> Labeled(std::int64_t after_upload_id,
                                            std::int64_t up_to_upload_id);
  // The labelled frames of closed phase `phase` (1-based), with their labels.
  Result<std::vector<LabeledFrame>> PhaseFrames(std::int64_t phase);
  // The highest upload id that labelled a frame; 0 when none.
  Result<std::int64_t> LastLabelingUpload();
  // The closed phases retention has marked (store.h, PhaseRecord): their
  // held-out frames are the ones marked kValidation.
  Result<std::vector<PhaseRecord>> MarkedPhases();

 private:
  class Impl;
  explicit ModelRegistry(std::unique_ptr<Impl> impl);
  Status SetActive(std::int64_t version, const std::string& note, bool rollback);
  std::unique_ptr<Impl> impl_;
};

}  // namespace framescope::store
