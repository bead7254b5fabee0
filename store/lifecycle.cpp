// The end of a stored frame's life (docs/store-schema.md, "Lifecycle"):
// the reads retention decides from, its marks, and crash-safe eviction.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <limits>
#include <string>

#include "framescope/store/store.h"
#include "sqlite.h"
#include "store_impl.h"

namespace framescope::store {
namespace {

const char* KeepName(Keep k) {
  return k == Keep::kValidation ? "validation" : k == Keep::kReplay ? "replay" : nullptr;
}

Keep KeepOf(const Stmt& st, int col) {
  if (st.IsNull(col)) return Keep::kNone;
  return st.Text(col) == "validation" ? Keep::kValidation : Keep::kReplay;
}

// The labelled frames (not being evicted) that `selection` takes, oldest
// first.
Result<std::vector<SpoolFrame>> ReadSpoolFrames(sqlite3* db, const LabelledSelection& selection) {
  FS_ASSIGN_OR_RETURN(
      auto st, PrepareLabelled(db,
                               "id, upload_id, captured_at, jpeg_bytes, coalesce(value, 0), keep, "
                               "coalesce(phase, 0)",
                               "frames", selection, "id"));
  std::vector<SpoolFrame> out;
  for (;;) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("retention: reading labelled frames"));
    if (!more) break;
    out.push_back({.id = st.Int(0),
                   .upload_id = st.Int(1),
                   .phase = st.Int(6),
                   .captured_at_ms = st.Int(2),
                   .jpeg_bytes = st.Int(3),
                   .value = st.Real(4),
                   .keep = KeepOf(st, 5)});
  }
  return out;
}

std::int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// spool/<name> -> <name>: jpeg_path is relative to store.dir.
std::string SpoolName(const std::string& jpeg_path) {
  return jpeg_path.substr(jpeg_path.rfind('/') + 1);
}

void BindKeep(Stmt& st, int i, Keep k) {
  if (const char* name = KeepName(k))
    st.Bind(i, std::string(name));
  else
    st.BindNull(i);
}

// Removes the files of rows marked `evicting` (a missing file is what a
// crash after its unlink leaves), fsyncs the directory, then deletes the
// rows and their labels.
Status RemoveMarked(int spool_fd, const std::string& spool_name, sqlite3* db,
                    const std::vector<std::pair<std::int64_t, std::string>>& rows) {
  for (const auto& [id, path] : rows) {
    if (::unlinkat(spool_fd, SpoolName(path).c_str(), 0) != 0 && errno != ENOENT)
      return ErrnoStatus("evicting frame " + std::to_string(id) + ": cannot remove '" + path + "'",
                         errno);
  }
  // The removals are durable before the rows go: a power loss cannot bring
  // back a file whose row no longer exists.
  if (::fsync(spool_fd) != 0) return ErrnoStatus("fsync '" + spool_name + "'", errno);
  return InTransaction(db, "evicting frames", [&]() -> Status {
    auto labels = Stmt::Prepare(db, "DELETE FROM labels WHERE frame_id = ?");
    if (!labels.ok()) return labels.status();
    FS_ASSIGN_OR_RETURN(
        auto frames, Stmt::Prepare(db, "DELETE FROM frames WHERE id = ? AND evicting IS NOT NULL"));
    for (const auto& row : rows) {
      labels->Bind(1, row.first);
      FS_RETURN_IF_ERROR(labels->Run("evicting: deleting labels"));
      frames.Bind(1, row.first);
      FS_RETURN_IF_ERROR(frames.Run("evicting: deleting the row"));
    }
    return Status::Ok();
  });
}

}  // namespace

Result<std::vector<SpoolFrame>> Store::Labeled(std::int64_t after_upload_id,
                                               std::int64_t up_to_upload_id) {
  return ReadSpoolFrames(impl_->db.get(),
                         LabelledSelection::Uploads(after_upload_id, up_to_upload_id));
}

Result<std::vector<SpoolFrame>> Store::PhaseFrames(std::int64_t phase) {
  return ReadSpoolFrames(impl_->db.get(), LabelledSelection::Phase(phase));
}

Result<std::vector<std::int64_t>> Store::PhaseCuts() {
  FS_ASSIGN_OR_RETURN(
      auto st, Stmt::Prepare(impl_->db.get(),
                             "SELECT DISTINCT last_upload_id FROM models WHERE last_upload_id > 0 "
                             "ORDER BY last_upload_id"));
  std::vector<std::int64_t> cuts;
  for (;;) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("retention: reading the phase cuts"));
    if (!more) break;
    cuts.push_back(st.Int(0));
  }
  return cuts;
}

Result<Stmt> PrepareLabelled(sqlite3* db, const std::string& columns, const std::string& from,
                             const LabelledSelection& selection, const std::string& order_by) {
  const std::string sql = "SELECT " + columns + " FROM " + from +
                          " WHERE frames.state = 'labeled' AND frames.evicting IS NULL AND " +
                          selection.where + " ORDER BY " + order_by;
  FS_ASSIGN_OR_RETURN(auto st, Stmt::Prepare(db, sql.c_str()));
  int parameter = 1;
  for (std::int64_t a : selection.args) st.Bind(parameter++, a);
  return st;
}

Result<std::vector<PhaseRecord>> ReadMarkedPhases(sqlite3* db) {
  FS_ASSIGN_OR_RETURN(
      auto st, Stmt::Prepare(db,
                             "SELECT number, after_upload_id, last_upload_id, replay_cap FROM "
                             "phases ORDER BY number"));
  std::vector<PhaseRecord> out;
  for (;;) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("retention: reading the marked phases"));
    if (!more) break;
    PhaseRecord p{st.Int(0), st.Int(1), st.Int(2), std::nullopt};
    if (!st.IsNull(3)) p.replay_cap = st.Int(3);
    out.push_back(p);
  }
  return out;
}

Result<std::vector<PhaseRecord>> Store::MarkedPhases() {
  return ReadMarkedPhases(impl_->db.get());
}

namespace {

Status WriteMarks(sqlite3* db, std::span<const std::pair<std::int64_t, Keep>> marks) {
  FS_ASSIGN_OR_RETURN(
      auto st, Stmt::Prepare(db,
                             "UPDATE frames SET keep = ? WHERE id = ? AND state = 'labeled' AND "
                             "evicting IS NULL"));
  for (const auto& [id, keep] : marks) {
    BindKeep(st, 1, keep);
    st.Bind(2, id);
    FS_RETURN_IF_ERROR(st.Run("retention: marking frame " + std::to_string(id)));
  }
  return Status::Ok();
}

}  // namespace

Status Store::MarkPhase(const PhaseRecord& phase,
                        std::span<const std::pair<std::int64_t, Keep>> marks) {
  sqlite3* db = impl_->db.get();
  return InTransaction(db, "retention: marking phase " + std::to_string(phase.number), [&] {
    FS_ASSIGN_OR_RETURN(
        auto st, Stmt::Prepare(db,
                               "INSERT INTO phases (number, after_upload_id, last_upload_id, "
                               "marked_at) VALUES (?, ?, ?, ?)"));
    st.Bind(1, phase.number)
        .Bind(2, phase.after_upload_id)
        .Bind(3, phase.last_upload_id)
        .Bind(4, NowMs());
    FS_RETURN_IF_ERROR(st.Run("retention: recording phase " + std::to_string(phase.number)));
    return WriteMarks(db, marks);
  });
}

Status Store::CapReplay(std::int64_t number, std::int64_t cap) {
  FS_ASSIGN_OR_RETURN(
      auto st, Stmt::Prepare(impl_->db.get(), "UPDATE phases SET replay_cap = ? WHERE number = ?"));
  st.Bind(1, cap).Bind(2, number);
  return st.Run("retention: capping phase " + std::to_string(number) + "'s replay frames at " +
                std::to_string(cap));
}

Status Store::SetKeep(std::span<const std::pair<std::int64_t, Keep>> marks) {
  if (marks.empty()) return Status::Ok();
  sqlite3* db = impl_->db.get();
  return InTransaction(db, "retention: marking frames", [&] { return WriteMarks(db, marks); });
}

Result<EvictionReport> Store::Evict(std::span<const std::int64_t> ids) {
  Impl& m = *impl_;
  sqlite3* db = m.db.get();
  std::vector<std::pair<std::int64_t, std::string>> marked;
  EvictionReport report;
  // 1. Mark, in one transaction, only what may go.
  Status s = InTransaction(db, "evicting frames", [&]() -> Status {
    FS_ASSIGN_OR_RETURN(
        auto look,
        Stmt::Prepare(db,
                      "SELECT jpeg_path, jpeg_bytes FROM frames WHERE id = ? AND state = "
                      "'labeled' AND keep IS NULL AND evicting IS NULL"));
    FS_ASSIGN_OR_RETURN(auto mark,
                        Stmt::Prepare(db, "UPDATE frames SET evicting = ? WHERE id = ?"));
    const std::int64_t now = NowMs();
    for (std::int64_t id : ids) {
      look.Bind(1, id);
      FS_ASSIGN_OR_RETURN(auto row, look.Step("evicting: reading frame " + std::to_string(id)));
      std::string path = row ? look.Text(0) : std::string();
      const std::int64_t bytes = row ? look.Int(1) : 0;
      look.Reset();
      if (!row) continue;  // not labelled, kept, or already going: never evicted here
      mark.Bind(1, now).Bind(2, id);
      FS_RETURN_IF_ERROR(mark.Run("evicting: marking frame " + std::to_string(id)));
      marked.emplace_back(id, std::move(path));
      ++report.frames;
      report.bytes += static_cast<std::uint64_t>(bytes);
    }
    return Status::Ok();
  });
  if (!s.ok()) return s;
  if (marked.empty()) return report;
  // 2. and 3. Files, then rows. A crash from here on leaves marked rows,
  // which the next Open finishes.
  FS_RETURN_IF_ERROR(RemoveMarked(m.spool_fd.get(), m.spool_name, db, marked));
  spool_bytes_ -= std::min<std::uint64_t>(spool_bytes_, report.bytes);
  return report;
}

Status Store::FinishEvictions() {
  Impl& m = *impl_;
  FS_ASSIGN_OR_RETURN(
      auto st,
      Stmt::Prepare(m.db.get(),
                    "SELECT id, jpeg_path FROM frames WHERE evicting IS NOT NULL ORDER BY id"));
  std::vector<std::pair<std::int64_t, std::string>> rows;
  for (;;) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("reconcile: reading interrupted evictions"));
    if (!more) break;
    rows.emplace_back(st.Int(0), st.Text(1));
  }
  st.Reset();
  if (rows.empty()) return Status::Ok();
  FS_RETURN_IF_ERROR(
      RemoveMarked(m.spool_fd.get(), m.spool_name, m.db.get(), rows).WithContext("reconcile"));
  report_.evictions_finished = rows.size();
  report_.notes.push_back(std::to_string(rows.size()) +
                          " eviction(s) interrupted by a stop: finished (file and row removed)");
  return Status::Ok();
}

Result<SpoolCounts> Store::Counts() {
  Impl& m = *impl_;
  if (!m.counts) {
    auto st = Stmt::Prepare(
        m.db.get(),
        "SELECT coalesce(sum(state = 'pending'), 0), coalesce(sum(state = 'uploading'), 0), "
        "coalesce(sum(state = 'labeled'), 0), coalesce(sum(state = 'failed'), 0), "
        "coalesce(sum(keep IS NOT NULL), 0), coalesce(sum(CASE WHEN keep IS NOT NULL THEN "
        "jpeg_bytes END), 0), coalesce(min(CASE WHEN state IN ('pending', 'uploading') THEN "
        "captured_at END), 0) FROM frames WHERE evicting IS NULL");
    if (!st.ok()) return st.status();
    m.counts.emplace(std::move(st).value());
  }
  Stmt& st = *m.counts;
  static const std::string kWhat = "counts";  // built once: no allocation per call
  FS_RETURN_IF_ERROR(st.Step(kWhat).status());
  SpoolCounts c;
  c.pending = st.Int(0);
  c.uploading = st.Int(1);
  c.labeled = st.Int(2);
  c.failed = st.Int(3);
  c.retained_frames = st.Int(4);
  c.retained_bytes = st.Int(5);
  c.oldest_pending_at_ms = st.Int(6);
  st.Reset();
  return c;
}

}  // namespace framescope::store
