// Crash reconciliation at open (docs/store-schema.md, "Start-up reconciliation"):
// the spool directory and the frames table made to agree again.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <map>

#include "framescope/base/durable_file.h"
#include "framescope/store/store.h"
#include "spool_dir.h"
#include "sqlite.h"
#include "store_impl.h"

namespace framescope::store {
namespace {

bool LooksLikeCompleteJpeg(int dir_fd, const std::string& name, std::int64_t& size) {
  UniqueFd fd(::openat(dir_fd, name.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return false;
  struct stat st;
  if (::fstat(fd.get(), &st) != 0 || st.st_size < 4) return false;
  size = st.st_size;
  unsigned char head[2], tail[2];
  if (::pread(fd.get(), head, 2, 0) != 2 || ::pread(fd.get(), tail, 2, st.st_size - 2) != 2)
    return false;
  return head[0] == 0xFF && head[1] == 0xD8 && tail[0] == 0xFF && tail[1] == 0xD9;
}

// spool/<captured_at_ms>-<segment>-<seq>[-k].jpg
bool ParseName(const std::string& name, FrameRecord& r) {
  long long at = 0;
  unsigned long long seg = 0, seq = 0;
  if (std::sscanf(name.c_str(), "%lld-%llu-%llu", &at, &seg, &seq) != 3) return false;
  r.captured_at_ms = at;
  r.segment = seg;
  r.seq = seq;
  return true;
}

}  // namespace

Status Store::FinishReconcile() {
  if (reconciled_) return Status::Ok();
  report_ = {};
  FS_RETURN_IF_ERROR(Reconcile());
  reconciled_ = true;
  return Status::Ok();
}

Status Store::CountSpoolRows() {
  FS_ASSIGN_OR_RETURN(
      auto st,
      Stmt::Prepare(impl_->db.get(),
                    "SELECT coalesce(sum(jpeg_bytes), 0) FROM frames WHERE evicting IS NULL"));
  FS_RETURN_IF_ERROR(st.Step("counting the spool").status());
  spool_bytes_ = static_cast<std::uint64_t>(st.Int(0));
  return Status::Ok();
}

Status Store::Reconcile() {
  Impl& m = *impl_;
  sqlite3* db = m.db.get();
  // First, so that neither the files nor the rows of a half-done eviction
  // are taken for a crash of another kind below.
  FS_RETURN_IF_ERROR(FinishEvictions());
  // The spool as it is on disk.
  std::map<std::string, bool> files;  // name -> matched by a row
  FS_RETURN_IF_ERROR(ForEachName(m.spool_fd.get(), m.spool_name, [&](const std::string& name) {
    if (name.rfind(kTempPrefix, 0) == 0 && name.size() > 4 && name.ends_with(kTempSuffix)) {
      // Never renamed into place, so never recorded or counted.
      ::unlinkat(m.spool_fd.get(), name.c_str(), 0);
      ++report_.temp_files_removed;
      return;
    }
    if (name.ends_with(".jpg")) files[name] = false;
  }));
  // A failure anywhere rolls every row change back (the files already
  // moved to quarantine stay there: they are not frames either way).
  return InTransaction(db, "reconcile", [&]() -> Status {
    auto rows = Stmt::Prepare(db, "SELECT id, jpeg_path, state, jpeg_bytes FROM frames");
    auto mark = Stmt::Prepare(db, "UPDATE frames SET state = 'failed', note = ? WHERE id = ?");
    if (!rows.ok() || !mark.ok()) return rows.ok() ? mark.status() : rows.status();
    spool_bytes_ = 0;
    while (true) {
      FS_ASSIGN_OR_RETURN(auto more, rows->Step("reconcile: reading rows"));
      if (!more) break;
      std::int64_t id = rows->Int(0);
      std::string path = rows->Text(1);
      std::string state = rows->Text(2);
      std::string name = path.substr(path.rfind('/') + 1);
      auto it = files.find(name);
      if (it != files.end()) {
        it->second = true;
        spool_bytes_ += static_cast<std::uint64_t>(rows->Int(3));
        continue;
      }
      if (state == "failed") continue;  // already reported at an earlier start
      ++report_.rows_without_file;
      report_.notes.push_back("row " + std::to_string(id) + " (" + path + ", " + state +
                              "): its JPEG is missing; marked 'failed'");
      mark->Bind(1, std::string("jpeg missing at start (was ") + state + ")").Bind(2, id);
      if (Status s = mark->Run("reconcile: marking row failed"); !s.ok()) return s;
    }
    rows->Reset();
    // A frame claimed by an upload that never finished (the daemon stopped or
    // was killed between claim and commit): it goes again. Uploads are
    // at-least-once; the labels of a frame are written once, at commit.
    auto requeue =
        Stmt::Prepare(db, "UPDATE frames SET state = 'pending' WHERE state = 'uploading'");
    if (!requeue.ok()) return requeue.status();
    if (Status s = requeue->Run("reconcile: requeueing interrupted uploads"); !s.ok()) return s;
    if (int n = sqlite3_changes(db); n > 0) {
      report_.uploads_requeued = static_cast<std::uint64_t>(n);
      report_.notes.push_back(
          std::to_string(n) +
          " frame(s) were being uploaded when the daemon stopped: pending again");
    }
    for (const auto& [name, matched] : files) {
      if (matched) continue;
      std::int64_t size = 0;
      FrameRecord r;
      if (!LooksLikeCompleteJpeg(m.spool_fd.get(), name, size) || !ParseName(name, r)) {
        FS_ASSIGN_OR_RETURN(auto q, OpenDir(m.dir + "/" + kQuarantineDir));
        if (::renameat(m.spool_fd.get(), name.c_str(), q.get(), name.c_str()) != 0)
          return ErrnoStatus("cannot move '" + name + "' to quarantine", errno);
        ++report_.files_quarantined;
        report_.notes.push_back("spool/" + name + ": not a complete JPEG; moved to quarantine/");
        continue;
      }
      // A complete file whose row never committed (a crash between rename and
      // insert): the frame was selected, so it is recorded, without scores.
      Stmt& ins = *m.insert;
      ins.Bind(1, static_cast<std::int64_t>(r.segment))
          .Bind(2, static_cast<std::int64_t>(r.seq))
          .Bind(3, r.captured_at_ms);
      for (int col = 4; col <= 8; ++col) ins.BindNull(col);
      ins.Bind(9, std::string(kSpoolDir) + "/" + name)
          .Bind(10, size)
          .Bind(11, std::string("adopted at start: file without row"));
      if (Status s = ins.Run("reconcile: adopting " + name); !s.ok()) return s;
      spool_bytes_ += static_cast<std::uint64_t>(size);
      ++report_.files_adopted;
      report_.notes.push_back("spool/" + name + ": JPEG without a row; recorded as 'pending'");
    }
    return Status::Ok();
  });
}

}  // namespace framescope::store
