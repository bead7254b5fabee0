#include "framescope/store/model_registry.h"

#include <optional>

#include "framescope/store/store.h"
#include "label_row.h"
#include "schema.h"
#include "sqlite.h"
#include "store_impl.h"

namespace framescope::store {
namespace {

constexpr const char* kColumns =
    "version, created_at, state, parent, phase, dir, last_upload_id, train_frames, "
    "replay_frames, validation_frames, map50, parent_map50, metrics, note";

std::optional<ModelState> ParseState(const std::string& s) {
  if (s == "candidate") return ModelState::kCandidate;
  if (s == "active") return ModelState::kActive;
  if (s == "rejected") return ModelState::kRejected;
  if (s == "retired") return ModelState::kRetired;
  return std::nullopt;
}

// The labelled frames (not being evicted) that `selection` takes, oldest
// first, with their labels.
Result<std::vector<LabeledFrame>> ReadLabeled(sqlite3* db, const std::string& dir,
                                              const LabelledSelection& selection) {
  FS_ASSIGN_OR_RETURN(
      auto st,
      PrepareLabelled(db,
                      "frames.id, frames.jpeg_path, coalesce(frames.value, 0), frames.upload_id, "
                      "l.class, l.score, l.x1, l.y1, l.x2, l.y2, frames.keep, "
                      "coalesce(frames.phase, 0)",
                      "frames LEFT JOIN labels l ON l.frame_id = frames.id", selection,
                      "frames.id, l.id"));
  std::vector<LabeledFrame> out;
  for (;;) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("models: reading labelled frames"));
    if (!more) break;
    const std::int64_t id = st.Int(0);
    if (out.empty() || out.back().id != id) {
      LabeledFrame f;
      f.id = id;
      f.jpeg_path = dir + "/" + st.Text(1);
      f.value = st.Real(2);
      f.upload_id = st.Int(3);
      f.phase = st.Int(11);
      if (!st.IsNull(10)) f.keep = st.Text(10) == "validation" ? Keep::kValidation : Keep::kReplay;
      out.push_back(std::move(f));
    }
    if (!st.IsNull(4)) {  // a frame without objects has one row of NULLs
      out.back().labels.push_back(LabelFromColumns(st, 4));
    }
  }
  return out;
}

}  // namespace

const char* ModelStateName(ModelState s) {
  switch (s) {
    case ModelState::kCandidate:
      return "candidate";
    case ModelState::kActive:
      return "active";
    case ModelState::kRejected:
      return "rejected";
    case ModelState::kRetired:
      return "retired";
  }
  return "candidate";
}

class ModelRegistry::Impl {
 public:
  DbHandle db;
  std::string dir;

  Result<std::vector<ModelRecord>> Select(const std::string& where) {
    const std::string sql = std::string("SELECT ") + kColumns + " FROM models " + where;
    FS_ASSIGN_OR_RETURN(auto st, Stmt::Prepare(db.get(), sql.c_str()));
    std::vector<ModelRecord> out;
    for (;;) {
      FS_ASSIGN_OR_RETURN(auto more, st.Step("models: listing versions"));
      if (!more) break;
      ModelRecord r;
      r.version = st.Int(0);
      r.created_at_ms = st.Int(1);
      auto state = ParseState(st.Text(2));
      if (!state)
        return Corrupt("models: version " + std::to_string(r.version) + " has state '" +
                       st.Text(2) + "'");
      r.state = *state;
      r.parent = st.Int(3);
      r.phase = st.Int(4);
      r.dir = st.Text(5);
      r.last_upload_id = st.Int(6);
      r.train_frames = st.Int(7);
      r.replay_frames = st.Int(8);
      r.validation_frames = st.Int(9);
      r.map50 = st.IsNull(10) ? std::nullopt : std::optional<double>(st.Real(10));
      r.parent_map50 = st.IsNull(11) ? std::nullopt : std::optional<double>(st.Real(11));
      r.metrics = st.Text(12);
      r.note = st.Text(13);
      out.push_back(std::move(r));
    }
    return out;
  }

  Result<ModelRecord> Get(std::int64_t version) {
    FS_ASSIGN_OR_RETURN(auto rows, Select("WHERE version = " + std::to_string(version)));
    if (rows.empty()) return NotFound("no model version " + std::to_string(version));
    return rows.front();
  }

  Result<std::int64_t> Scalar(const char* sql, const std::string& what) {
    FS_ASSIGN_OR_RETURN(auto st, Stmt::Prepare(db.get(), sql));
    FS_ASSIGN_OR_RETURN(auto more, st.Step(what));
    return more ? st.Int(0) : 0;
  }
};

ModelRegistry::ModelRegistry(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ModelRegistry::~ModelRegistry() = default;

Result<std::unique_ptr<ModelRegistry>> ModelRegistry::Open(const std::string& dir) {
  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  FS_ASSIGN_OR_RETURN(auto db, OpenMigrated(dir, Store::kSchemaVersion, "models"));
  impl->db = std::move(db);
  return std::unique_ptr<ModelRegistry>(new ModelRegistry(std::move(impl)));
}

Result<std::int64_t> ModelRegistry::Add(const ModelRecord& r) {
  if (r.state == ModelState::kActive)
    return InvalidArgument("models: a version becomes active only through Promote");
  FS_ASSIGN_OR_RETURN(
      auto st,
      Stmt::Prepare(impl_->db.get(),
                    "INSERT INTO models (created_at, state, parent, phase, dir, "
                    "last_upload_id, train_frames, replay_frames, validation_frames, map50, "
                    "parent_map50, metrics, note) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
  st.Bind(1, r.created_at_ms).Bind(2, std::string(ModelStateName(r.state)));
  if (r.parent > 0) {
    st.Bind(3, r.parent);
  } else {
    st.BindNull(3);
  }
  st.Bind(4, r.phase).Bind(5, r.dir).Bind(6, r.last_upload_id).Bind(7, r.train_frames);
  st.Bind(8, r.replay_frames).Bind(9, r.validation_frames);
  if (r.map50) {
    st.Bind(10, *r.map50);
  } else {
    st.BindNull(10);
  }
  if (r.parent_map50) {
    st.Bind(11, *r.parent_map50);
  } else {
    st.BindNull(11);
  }
  st.Bind(12, r.metrics).Bind(13, r.note);
  sqlite3* db = impl_->db.get();
  std::int64_t version = 0;
  const Status added = InTransaction(db, "models: adding a version", [&]() -> Status {
    FS_RETURN_IF_ERROR(st.Run("models: adding a version"));
    version = static_cast<std::int64_t>(sqlite3_last_insert_rowid(db));
    return Exec(db, kAssignPhasesSql,
                "models: closing the phase of version " + std::to_string(version));
  });
  if (!added.ok()) return added;
  return version;
}

Status ModelRegistry::SetActive(std::int64_t version, const std::string& note, bool rollback) {
  sqlite3* db = impl_->db.get();
  return InTransaction(db, "models: changing the active version", [&]() -> Status {
    FS_ASSIGN_OR_RETURN(auto target, impl_->Get(version));
    const std::string v = std::to_string(version);
    if (target.state == ModelState::kActive)
      return InvalidArgument("model version " + v + " is already active");
    if (!rollback && target.state != ModelState::kCandidate)
      return InvalidArgument("model version " + v + " is " + ModelStateName(target.state) +
                             ", not a candidate");
    if (rollback && target.state == ModelState::kCandidate)
      return InvalidArgument("model version " + v +
                             " is a candidate that was never judged; rollback takes a retired "
                             "or rejected version");
    FS_RETURN_IF_ERROR(
        Exec(db, "UPDATE models SET state = 'retired' WHERE state = 'active'", "models: retiring"));
    FS_ASSIGN_OR_RETURN(
        auto st, Stmt::Prepare(db,
                               "UPDATE models SET state = 'active', note = CASE WHEN ? = '' THEN "
                               "note ELSE ? END WHERE version = ?"));
    st.Bind(1, note).Bind(2, note).Bind(3, version);
    return st.Run("models: activating version " + v);
  });
}

Status ModelRegistry::Promote(std::int64_t version, const std::string& note) {
  return SetActive(version, note, /*rollback=*/false);
}

Status ModelRegistry::Rollback(std::int64_t version, const std::string& note) {
  return SetActive(version, note, /*rollback=*/true);
}

Status ModelRegistry::Reject(std::int64_t version, const std::string& note) {
  FS_ASSIGN_OR_RETURN(auto target, impl_->Get(version));
  if (target.state != ModelState::kCandidate)
    return InvalidArgument("model version " + std::to_string(version) + " is " +
                           ModelStateName(target.state) + ", not a candidate");
  FS_ASSIGN_OR_RETURN(
      auto st, Stmt::Prepare(impl_->db.get(),
                             "UPDATE models SET state = 'rejected', note = ? WHERE version = ?"));
  st.Bind(1, note).Bind(2, version);
  return st.Run("models: rejecting version " + std::to_string(version));
}

Result<std::vector<ModelRecord>> ModelRegistry::List() {
  return impl_->Select("ORDER BY version");
}

Result<std::optional<ModelRecord>> ModelRegistry::Active() {
  FS_ASSIGN_OR_RETURN(auto rows, impl_->Select("WHERE state = 'active'"));
  if (rows.empty()) return std::optional<ModelRecord>();
  return std::optional<ModelRecord>(rows.front());
}

Result<std::int64_t> ModelRegistry::LastCoveredUpload() {
  return impl_->Scalar("SELECT coalesce(max(last_upload_id), 0) FROM models",
                       "models: last covered upload");
}

Result<std::int64_t> ModelRegistry::LastLabelingUpload() {
  return impl_->Scalar("SELECT coalesce(max(upload_id), 0) FROM frames WHERE state = 'labeled'",
                       "models: last labelling upload");
}

Result<std::vector<PhaseRecord>> ModelRegistry::MarkedPhases() {
  return ReadMarkedPhases(impl_->db.get());
}

Result<std::vector<LabeledFrame>> ModelRegistry::Labeled(std::int64_t after_upload_id,
                                                         std::int64_t up_to_upload_id) {
  return ReadLabeled(impl_->db.get(), impl_->dir,
                     LabelledSelection::Uploads(after_upload_id, up_to_upload_id));
}

Result<std::vector<LabeledFrame>> ModelRegistry::PhaseFrames(std::int64_t phase) {
  return ReadLabeled(impl_->db.get(), impl_->dir, LabelledSelection::Phase(phase));
}

}  // namespace framescope::store
