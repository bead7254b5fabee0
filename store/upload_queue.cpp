#include "framescope/store/upload_queue.h"

#include <optional>

#include "disk_reserve.h"
#include "framescope/store/store.h"
#include "label_row.h"
#include "sqlite.h"

namespace framescope::store {

class UploadQueue::Impl {
 public:
  std::string dir;
  std::int64_t history_rows = 0;
  DbHandle db;
  std::optional<Stmt> count_pending, select_pending, claim, insert_upload, set_state, delete_labels,
      insert_label, fold_totals, fold_delete;
};

bool UploadQueue::ReleaseReserve() {
  return DiskReserve(impl_->dir).Release();
}

UploadQueue::UploadQueue(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
UploadQueue::~UploadQueue() = default;

Result<std::unique_ptr<UploadQueue>> UploadQueue::Open(const std::string& dir,
                                                       std::int64_t history_rows) {
  if (history_rows < 1)
    return InvalidArgument("uplink: history_rows = " + std::to_string(history_rows) +
                           ": must be >= 1");
  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  impl->history_rows = history_rows;
  FS_ASSIGN_OR_RETURN(auto opened, OpenMigrated(dir, Store::kSchemaVersion, "uplink"));
  impl->db = std::move(opened);
  sqlite3* db = impl->db.get();
  struct {
    std::optional<Stmt>* slot;
    const char* sql;
  } statements[] = {
      {&impl->count_pending, "SELECT count(*) FROM frames WHERE state = 'pending'"},
      {&impl->select_pending,
       "SELECT id, jpeg_path, jpeg_bytes, attempts FROM frames WHERE state = 'pending' "
       "ORDER BY id LIMIT ?"},
      {&impl->claim,
       "UPDATE frames SET state = 'uploading', attempts = attempts + 1 "
       "WHERE id = ? AND state = 'pending'"},
      {&impl->insert_upload,
       "INSERT INTO uploads (started_at, frames, bytes_up, bytes_down, latency_ms, http_status, "
       "outcome, model_version, error) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)"},
      {&impl->set_state,
       "UPDATE frames SET state = ?, note = ?, upload_id = ? WHERE id = ? AND state = 'uploading'"},
      {&impl->delete_labels, "DELETE FROM labels WHERE frame_id = ?"},
      {&impl->insert_label,
       "INSERT INTO labels (frame_id, class, score, x1, y1, x2, y2, model_version) "
       "VALUES (?, ?, ?, ?, ?, ?, ?, ?)"},
      // Rows up to ?1 folded into the totals, then deleted, in Finish's
      // transaction: the sums never count a row twice or lose one.
      {&impl->fold_totals,
       "UPDATE upload_totals SET uploads = uploads + t.n, frames = frames + t.f, "
       "bytes_up = bytes_up + t.u, bytes_down = bytes_down + t.d FROM (SELECT count(*) AS n, "
       "coalesce(sum(frames), 0) AS f, coalesce(sum(bytes_up), 0) AS u, "
       "coalesce(sum(bytes_down), 0) AS d FROM uploads WHERE id <= ?1) AS t WHERE id = 1"},
      {&impl->fold_delete, "DELETE FROM uploads WHERE id <= ?1"},
  };
  for (auto& st : statements) {
    FS_ASSIGN_OR_RETURN(auto p, Stmt::Prepare(db, st.sql));
    st.slot->emplace(std::move(p));
  }
  return std::unique_ptr<UploadQueue>(new UploadQueue(std::move(impl)));
}

Result<std::vector<PendingFrame>> UploadQueue::Claim(std::size_t max_frames) {
  Impl& m = *impl_;
  std::vector<PendingFrame> out;
  Status s = InTransaction(m.db.get(), "uplink: claiming frames", [&]() -> Status {
    Stmt& sel = *m.select_pending;
    sel.Bind(1, static_cast<std::int64_t>(max_frames));
    while (true) {
      auto more = sel.Step("uplink: reading pending frames");
      if (!more.ok()) {
        sel.Reset();
        return more.status();
      }
      if (!*more) break;
      PendingFrame f;
      f.id = sel.Int(0);
      f.jpeg_path = m.dir + "/" + sel.Text(1);
      f.jpeg_bytes = sel.Int(2);
      f.attempts = sel.Int(3) + 1;
      out.push_back(std::move(f));
    }
    sel.Reset();
    for (const PendingFrame& f : out)
      FS_RETURN_IF_ERROR(
          m.claim->Bind(1, f.id).Run("uplink: claiming frame " + std::to_string(f.id)));
    return Status::Ok();
  });
  if (!s.ok()) return s;
  return out;
}

Result<std::int64_t> UploadQueue::Finish(const UploadRecord& u,
                                         std::span<const FrameOutcome> frames) {
  Impl& m = *impl_;
  std::size_t labeled = 0, rejected = 0;
  for (const FrameOutcome& f : frames) {
    labeled += f.outcome == Outcome::kLabeled;
    rejected += f.outcome == Outcome::kRejected;
  }
  const char* outcome = labeled == frames.size() ? "labeled"
                        : labeled > 0            ? "partial"
                        : rejected > 0           ? "rejected"
                                                 : "retry";
  std::int64_t upload_id = 0;
  Status s = InTransaction(m.db.get(), "uplink: recording an upload", [&]() -> Status {
    Stmt& up = *m.insert_upload;
    up.Bind(1, u.started_at_ms)
        .Bind(2, static_cast<std::int64_t>(frames.size()))
        .Bind(3, u.bytes_up)
        .Bind(4, u.bytes_down)
        .Bind(5, u.latency_ms)
        .Bind(6, static_cast<std::int64_t>(u.http_status))
        .Bind(7, std::string(outcome));
    if (u.model_version.empty())
      up.BindNull(8);
    else
      up.Bind(8, u.model_version);
    if (u.error.empty())
      up.BindNull(9);
    else
      up.Bind(9, u.error);
    FS_RETURN_IF_ERROR(up.Run("uplink: recording an upload"));
    upload_id = sqlite3_last_insert_rowid(m.db.get());
    // Ids keep rising (the newest row is never folded), so frames.upload_id
    // and the phases' cuts stay comparable after old rows are gone.
    if (upload_id % kFoldEvery == 0 && upload_id > m.history_rows) {
      const std::int64_t through = upload_id - m.history_rows;
      FS_RETURN_IF_ERROR(m.fold_totals->Bind(1, through).Run("uplink: folding old uploads"));
      FS_RETURN_IF_ERROR(m.fold_delete->Bind(1, through).Run("uplink: folding old uploads"));
    }
    for (const FrameOutcome& f : frames) {
      Stmt& st = *m.set_state;
      const std::string what = "uplink: finishing frame " + std::to_string(f.id);
      switch (f.outcome) {
        case Outcome::kLabeled:
          st.Bind(1, std::string("labeled")).BindNull(2).Bind(3, upload_id);
          break;
        case Outcome::kRetry:
          st.Bind(1, std::string("pending")).BindNull(2).BindNull(3);
          break;
        case Outcome::kRejected:
          st.Bind(1, std::string("failed"))
              .Bind(2, "rejected by the oracle: " + f.reason)
              .BindNull(3);
          break;
      }
      FS_RETURN_IF_ERROR(st.Bind(4, f.id).Run(what));
      // Not 'uploading' any more (finished before): leave it and its labels.
      if (sqlite3_changes(m.db.get()) == 0 || f.outcome != Outcome::kLabeled) continue;
      FS_RETURN_IF_ERROR(m.delete_labels->Bind(1, f.id).Run(what));
      for (const Label& l : f.labels) {
        m.insert_label->Bind(1, f.id)
            .Bind(2, std::int64_t{l.class_id})
            .Bind(3, l.score)
            .Bind(4, l.x1)
            .Bind(5, l.y1)
            .Bind(6, l.x2)
            .Bind(7, l.y2)
            .Bind(8, u.model_version);
        FS_RETURN_IF_ERROR(m.insert_label->Run(what));
      }
    }
    return Status::Ok();
  });
  if (!s.ok()) return s;
  return upload_id;
}

Result<std::int64_t> UploadQueue::CountPending() {
  Stmt& st = *impl_->count_pending;
  FS_RETURN_IF_ERROR(st.Step("uplink: counting pending frames").status());
  std::int64_t n = st.Int(0);
  st.Reset();
  return n;
}

Result<UplinkTotals> UploadQueue::Totals() {
  UplinkTotals t;
  FS_ASSIGN_OR_RETURN(
      auto up, Stmt::Prepare(impl_->db.get(),
                             "SELECT (SELECT count(*) FROM uploads) + t.uploads, "
                             "(SELECT coalesce(sum(bytes_up), 0) FROM uploads) + t.bytes_up, "
                             "(SELECT coalesce(sum(bytes_down), 0) FROM uploads) + t.bytes_down "
                             "FROM upload_totals AS t WHERE t.id = 1"));
  FS_RETURN_IF_ERROR(up.Step("uplink: totals").status());
  t.uploads = up.Int(0);
  t.bytes_up = up.Int(1);
  t.bytes_down = up.Int(2);
  FS_ASSIGN_OR_RETURN(
      auto st, Stmt::Prepare(impl_->db.get(), "SELECT state, count(*) FROM frames GROUP BY state"));
  while (true) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("uplink: counting frames"));
    if (!more) break;
    std::string state = st.Text(0);
    std::int64_t n = st.Int(1);
    if (state == "pending") t.pending = n;
    if (state == "uploading") t.uploading = n;
    if (state == "labeled") t.labeled = n;
    if (state == "failed") t.failed = n;
  }
  return t;
}

Result<std::vector<Label>> UploadQueue::LabelsOf(std::int64_t frame_id) {
  FS_ASSIGN_OR_RETURN(
      auto st, Stmt::Prepare(impl_->db.get(),
                             "SELECT class, score, x1, y1, x2, y2 FROM labels WHERE frame_id = ? "
                             "ORDER BY id"));
  st.Bind(1, frame_id);
  std::vector<Label> out;
  while (true) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("reading labels"));
    if (!more) break;
    out.push_back(LabelFromColumns(st, 0));
  }
  return out;
}

}  // namespace framescope::store
