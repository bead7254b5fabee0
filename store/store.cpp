#include "framescope/store/store.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string_view>

#include "disk_reserve.h"
#include "frame_row.h"
#include "framescope/base/durable_file.h"
#include "sqlite.h"
#include "store_impl.h"

namespace framescope::store {
namespace {

constexpr const char* kDbName = "framescope.db";
constexpr const char* kSpoolDir = "spool";
constexpr const char* kQuarantineDir = "quarantine";
constexpr const char* kLockName = "lock";

// Takes store.dir/lock (flock, exclusive) for as long as the returned fd
// lives: one process owns a store, so a second daemon on the same store.dir
// cannot requeue the first one's uploads (docs/store-schema.md, "One owner").
// The file holds the owner's pid, for the second one's error; it is never
// removed, so a restart on a full disk finds it there.
Result<UniqueFd> LockStore(int dir_fd, const std::string& key) {
  UniqueFd fd(::openat(dir_fd, kLockName, O_RDWR | O_CREAT | O_CLOEXEC, 0640));
  if (fd.get() < 0) return ErrnoStatus(key + ": cannot open its lock file", errno);
  if (::flock(fd.get(), LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    if (err != EWOULDBLOCK) return ErrnoStatus(key + ": cannot lock it", err);
    char pid[32] = {};
    const ssize_t n = ::pread(fd.get(), pid, sizeof pid - 1, 0);
    std::string owner = n > 0 ? std::string(pid, static_cast<std::size_t>(n)) : "";
    while (!owner.empty() && (owner.back() == '\n' || owner.back() == ' ')) owner.pop_back();
    return PermissionDenied(key + ": in use by another process" +
                            (owner.empty() ? std::string() : " (pid " + owner + ")") +
                            "; one framescoped per store.dir");
  }
  // Best effort: the pid only improves the error above, and a full disk
  // must not stop the start.
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd.get(), 0) == 0) (void)!::pwrite(fd.get(), pid.data(), pid.size(), 0);
  return fd;
}

// Calls `fn` with every name in the directory `dir_fd` (not "." or ".."),
// read from a duplicate of the fd so the caller's stays usable. `fn` may
// remove the entry it is given. Errors name `dir_name`.
Status ForEachName(int dir_fd, const std::string& dir_name,
                   const std::function<void(const std::string&)>& fn) {
  int dup = ::dup(dir_fd);
  if (dup < 0) return ErrnoStatus("cannot read '" + dir_name + "'", errno);
  std::unique_ptr<DIR, int (*)(DIR*)> d(::fdopendir(dup), &::closedir);
  if (!d) {
    ::close(dup);
    return ErrnoStatus("cannot read '" + dir_name + "'", errno);
  }
  ::rewinddir(d.get());
  while (dirent* e = ::readdir(d.get())) {
    const std::string name = e->d_name;
    if (name != "." && name != "..") fn(name);
  }
  return Status::Ok();
}

// JPEGs in the spool directory (not temp files, not quarantine).
Result<std::size_t> CountSpoolJpegs(int spool_fd, const std::string& spool_name) {
  std::size_t n = 0;
  FS_RETURN_IF_ERROR(ForEachName(spool_fd, spool_name, [&](const std::string& name) {
    n += name.ends_with(".jpg") && !name.starts_with(kTempPrefix);
  }));
  return n;
}

// Migrations from the first release on: kMigrations[v] takes user_version
// v to v + 1. Never edit a released step; add one.
const char* const kMigrations[] = {
    R"sql(
CREATE TABLE frames (
  id          INTEGER PRIMARY KEY,
  segment     INTEGER NOT NULL,
  seq         INTEGER NOT NULL,
  captured_at INTEGER NOT NULL,
  value       REAL,
  tntk        REAL,
  mmd         REAL,
  dynamics    REAL,
  w_s         REAL,
  selected    INTEGER NOT NULL DEFAULT 1,
  state       TEXT NOT NULL CHECK (state IN ('pending', 'uploading', 'labeled', 'failed')),
  jpeg_path   TEXT NOT NULL UNIQUE,
  jpeg_bytes  INTEGER NOT NULL,
  note        TEXT
);
CREATE INDEX frames_by_state ON frames (state, id);
CREATE TABLE reference (
  id   INTEGER PRIMARY KEY CHECK (id = 1),
  dim  INTEGER NOT NULL,
  rows INTEGER NOT NULL,
  data BLOB NOT NULL
);
)sql",
    // 2: the uplink (issue 4): attempts and the successful upload per frame,
    // every upload attempt with its bytes, and the labels.
    R"sql(
ALTER TABLE frames ADD COLUMN attempts INTEGER NOT NULL DEFAULT 0;
ALTER TABLE frames ADD COLUMN upload_id INTEGER;
CREATE TABLE uploads (
  id            INTEGER PRIMARY KEY,
  started_at    INTEGER NOT NULL,
  frames        INTEGER NOT NULL,
  bytes_up      INTEGER NOT NULL,
  bytes_down    INTEGER NOT NULL,
  latency_ms    INTEGER NOT NULL,
  http_status   INTEGER NOT NULL,
  outcome       TEXT NOT NULL CHECK (outcome IN ('labeled', 'partial', 'retry', 'rejected')),
  model_version TEXT,
  error         TEXT
);
CREATE TABLE labels (
  id            INTEGER PRIMARY KEY,
  frame_id      INTEGER NOT NULL REFERENCES frames (id),
  class         INTEGER NOT NULL,
  score         REAL NOT NULL,
  x1            REAL NOT NULL,
  y1            REAL NOT NULL,
  x2            REAL NOT NULL,
  y2            REAL NOT NULL,
  model_version TEXT NOT NULL
);
CREATE INDEX labels_by_frame ON labels (frame_id);
)sql",
    // 3: the learning loop (issue 7): model versions.
    R"sql(
CREATE TABLE models (
  version           INTEGER PRIMARY KEY,
  created_at        INTEGER NOT NULL,
  state             TEXT NOT NULL CHECK (state IN ('candidate', 'active', 'rejected', 'retired')),
  parent            INTEGER REFERENCES models (version),
  phase             INTEGER NOT NULL,
  dir               TEXT NOT NULL UNIQUE,
  last_upload_id    INTEGER NOT NULL,
  train_frames      INTEGER NOT NULL,
  replay_frames     INTEGER NOT NULL,
  validation_frames INTEGER NOT NULL,
  map50             REAL,
  parent_map50      REAL,
  metrics           TEXT,
  note              TEXT
);
CREATE UNIQUE INDEX models_one_active ON models (state) WHERE state = 'active';
CREATE INDEX frames_by_upload ON frames (upload_id) WHERE state = 'labeled';
)sql",
    // 4: the spool lifecycle (issue 18): what retention keeps, evictions in
    // progress, the phases it has marked, and the totals of upload rows
    // folded away (UploadQueue keeps the newest history_rows).
    R"sql(
ALTER TABLE frames ADD COLUMN keep TEXT CHECK (keep IN ('validation', 'replay'));
ALTER TABLE frames ADD COLUMN evicting INTEGER;
CREATE INDEX frames_evicting ON frames (id) WHERE evicting IS NOT NULL;
CREATE TABLE phases (
  number          INTEGER PRIMARY KEY,
  after_upload_id INTEGER NOT NULL,
  last_upload_id  INTEGER NOT NULL,
  marked_at       INTEGER NOT NULL,
  replay_cap      INTEGER
);
CREATE TABLE upload_totals (
  id         INTEGER PRIMARY KEY CHECK (id = 1),
  uploads    INTEGER NOT NULL,
  frames     INTEGER NOT NULL,
  bytes_up   INTEGER NOT NULL,
  bytes_down INTEGER NOT NULL
);
INSERT INTO upload_totals VALUES (1, 0, 0, 0, 0);
)sql",
};
static_assert(std::size(kMigrations) == Store::kSchemaVersion);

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

// The one reader of the `reference` row: its width and rows; kNotFound
// when none is saved.
Status ReadReferenceRow(sqlite3* db, std::size_t& dim, std::vector<double>& rows) {
  FS_ASSIGN_OR_RETURN(auto st,
                      Stmt::Prepare(db, "SELECT dim, rows, data FROM reference WHERE id = 1"));
  auto has = st.Step("reading the FL-MMD reference");
  if (!has.ok()) return has.status();
  if (!*has) return NotFound("no FL-MMD reference saved yet (the reservoir is not full)");
  dim = static_cast<std::size_t>(st.Int(0));
  auto blob = st.Blob(2);
  if (dim == 0 || blob.size() != static_cast<std::size_t>(st.Int(1)) * dim * sizeof(double))
    return Corrupt("the saved FL-MMD reference has the wrong size");
  rows.resize(blob.size() / sizeof(double));
  std::memcpy(rows.data(), blob.data(), blob.size());
  return Status::Ok();
}

}  // namespace

Store::Store(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Store::~Store() = default;

Result<std::unique_ptr<Store>> Store::Open(const config::StoreConfig& config) {
  // A full disk: migrating and reconciling write. The reserve is there for
  // this (docs/store-schema.md, "A full disk"); once released, try again.
  bool released = false;
  auto store = OpenOnce(config);
  if (!store.ok() && store.status().code() == Code::kUnavailable &&
      (released = DiskReserve(config.dir).Release()))
    store = OpenOnce(config);
  if (!store.ok()) return store.status();
  Store& s = **store;
  s.reserve_bytes_ = config.reserve_bytes;
  Status r = s.Reconcile();
  if (r.code() == Code::kUnavailable && !released && (released = s.ReleaseReserve())) {
    s.report_ = {};
    r = s.Reconcile();
  }
  if (r.code() == Code::kUnavailable) {
    // Still full: the store opens unreconciled, so the daemon runs and says
    // so; FinishReconcile tries again once there is room. Until then no
    // frame is added, and the count below stands in for the spool's.
    s.report_ = {};
    s.report_.notes.push_back("the disk is full: reconciling waits for space (" + r.message() +
                              ")");
    FS_RETURN_IF_ERROR(s.CountSpoolRows());
    return store;
  }
  if (!r.ok()) return r.WithContext("store.dir = \"" + config.dir + "\": reconciling at start");
  s.reconciled_ = true;
  if (released)
    s.report_.notes.push_back("the disk was full: released the " +
                              std::to_string(config.reserve_bytes) +
                              "-byte reserve (store.reserve_bytes) to reconcile");
  s.HoldReserve();
  return store;
}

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

bool Store::HoldReserve() {
  auto held = impl_->reserve.Hold(reserve_bytes_);
  // An error (not ENOSPC) leaves the reserve as it was: the store works
  // without one, only a full disk finds it missing.
  return held.ok() ? *held : reserve_held();
}

bool Store::ReleaseReserve() {
  return impl_->reserve.Release();
}

bool Store::reserve_held() const {
  return impl_->reserve.held();
}

std::int64_t Store::FreeBytes() const {
  return impl_->reserve.FreeBytes();
}

Result<std::unique_ptr<Store>> Store::OpenOnce(const config::StoreConfig& config) {
  auto impl = std::make_unique<Impl>();
  impl->dir = config.dir;
  impl->reserve = DiskReserve(config.dir);
  const std::string key = "store.dir = \"" + config.dir + "\"";
  auto top = OpenDir(config.dir);
  if (!top.ok()) return top.status().WithContext(key);
  if (::faccessat(top->get(), ".", W_OK, AT_EACCESS) != 0) {
    const int err = errno;
    Status st = ErrnoStatus(key + ": not writable", err);
    // The packaged units' ProtectSystem=strict is the usual cause: say so,
    // since the directory itself looks writable from a root shell.
    if (err == EROFS)
      return Status(st.code(), st.message() +
                                   "; under systemd only the unit's StateDirectory= and "
                                   "ReadWritePaths= are writable (docs/operations.md)");
    return st;
  }
  FS_ASSIGN_OR_RETURN(auto lock, LockStore(top->get(), key));
  impl->lock_fd = std::move(lock);
  impl->spool_name = config.dir + "/" + kSpoolDir;
  auto spool = OpenDir(impl->spool_name);
  if (!spool.ok()) return spool.status().WithContext(key);
  impl->spool_fd = std::move(spool).value();

  const std::string db_path = config.dir + "/" + kDbName;
  sqlite3* raw = nullptr;
  int rc =
      sqlite3_open_v2(db_path.c_str(), &raw,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  impl->db.reset(raw);
  if (rc != SQLITE_OK) return SqliteError(raw, rc, key + ": cannot open '" + db_path + "'");
  sqlite3* db = impl->db.get();
  sqlite3_busy_timeout(db, 5000);
  // Before anything writes to it (the WAL switch below writes the header):
  // no schema yet is a new store, or a database that is not ours, or one
  // that was lost (emptied, replaced) under a spool that still holds
  // frames. Migrating the last two would re-adopt every JPEG as pending and
  // upload frames that were labelled already. A file that is not a
  // database at all fails here too, and is reported below.
  if (auto early = Stmt::Prepare(db, "PRAGMA user_version"); early.ok()) {
    auto has = early->Step("schema version");
    if (has.ok() && *has && early->Int(0) == 0) {
      auto tables = Stmt::Prepare(db, "SELECT count(*) FROM sqlite_master");
      if (!tables.ok()) return tables.status().WithContext(key);
      auto more = tables->Step("reading the schema");
      if (!more.ok()) return more.status().WithContext(key);
      if (tables->Int(0) > 0)
        return Corrupt(key + ": '" + db_path +
                       "' is a SQLite database but not framescoped's (it has tables and no "
                       "schema version)");
      auto jpegs = CountSpoolJpegs(impl->spool_fd.get(), impl->spool_name);
      if (!jpegs.ok()) return jpegs.status().WithContext(key);
      if (*jpegs > 0)
        return Corrupt(key + ": '" + db_path + "' is empty but " + impl->spool_name + " holds " +
                       std::to_string(*jpegs) +
                       " JPEG(s): the database was lost or replaced; refusing to take them all "
                       "for pending frames (restore the database, or move the spool away to "
                       "start afresh)");
    }
  }
  // WAL + synchronous = FULL: a committed row survives power loss. The WAL
  // and its index persist across a clean stop, at most journal_size_limit
  // long: a restart on a full disk then finds them allocated instead of
  // having to create them (docs/store-schema.md, "A full disk").
  int persist_wal = 1;
  sqlite3_file_control(db, "main", SQLITE_FCNTL_PERSIST_WAL, &persist_wal);
  Status s = Exec(db,
                  "PRAGMA journal_mode = WAL; PRAGMA synchronous = FULL; "
                  "PRAGMA journal_size_limit = 4194304;",
                  "'" + db_path + "'");
  if (s.code() == Code::kCorrupt)
    return Corrupt(key + ": '" + db_path + "' is not a SQLite database (" + s.message() + ")");
  FS_RETURN_IF_ERROR(s);

  // Migrate.
  FS_ASSIGN_OR_RETURN(auto version_stmt, Stmt::Prepare(db, "PRAGMA user_version"));
  FS_RETURN_IF_ERROR(version_stmt.Step("schema version").status());
  std::int64_t version = version_stmt.Int(0);
  version_stmt.Reset();
  if (version > kSchemaVersion)
    return InvalidArgument(key + ": database schema version " + std::to_string(version) +
                           " is newer than this framescoped (" + std::to_string(kSchemaVersion) +
                           ")");
  for (std::int64_t v = version; v < kSchemaVersion; ++v) {
    std::string sql = std::string("BEGIN IMMEDIATE;") + kMigrations[v] +
                      "PRAGMA user_version = " + std::to_string(v + 1) + "; COMMIT;";
    Status m = Exec(db, sql.c_str(), "migrating the database to schema " + std::to_string(v + 1));
    if (!m.ok()) {
      (void)Exec(db, "ROLLBACK", "rollback");
      return m.WithContext(key);
    }
  }
  FS_ASSIGN_OR_RETURN(
      auto insert,
      Stmt::Prepare(
          db,
          "INSERT INTO frames (segment, seq, captured_at, value, tntk, mmd, dynamics, w_s, "
          "selected, state, jpeg_path, jpeg_bytes, note) "
          "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 1, 'pending', ?, ?, ?)"));
  impl->insert.emplace(std::move(insert));

  std::unique_ptr<Store> store(new Store(std::move(impl)));
  store->dir_ = config.dir;
  store->quota_bytes_ = config.quota_bytes;
  return store;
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

Result<std::int64_t> Store::AddSelected(const FrameRecord& r, std::span<const std::uint8_t> jpeg) {
  Impl& m = *impl_;
  last_refusal_ = Refusal::kNone;
  if (!reconciled_) {
    last_refusal_ = Refusal::kDiskFull;
    return Unavailable("the store is not reconciled yet: the disk under store.dir is full");
  }
  // Selected JPEGs never use the reserve's room: once it went to the
  // database (here, or the uplink's), frames wait until it is held again.
  if (reserve_bytes_ > 0 && !m.reserve.held()) {
    last_refusal_ = Refusal::kDiskFull;
    return Unavailable("the disk reserve (store.reserve_bytes = " + std::to_string(reserve_bytes_) +
                       ") is not held: the disk under store.dir is full");
  }
  if (static_cast<std::int64_t>(spool_bytes_ + jpeg.size()) > quota_bytes_) {
    last_refusal_ = Refusal::kQuota;
    return Unavailable("store.quota_bytes = " + std::to_string(quota_bytes_) +
                       " reached (spool holds " + std::to_string(spool_bytes_) + " bytes)");
  }
  char base[96];
  std::snprintf(base, sizeof base, "%" PRId64 "-%" PRIu64 "-%" PRIu64, r.captured_at_ms, r.segment,
                r.seq);
  std::string name = std::string(base) + ".jpg";
  // Never replace an existing file: a name taken (same millisecond, seq
  // restarted) gets a suffix.
  for (int k = 1; ::faccessat(m.spool_fd.get(), name.c_str(), F_OK, 0) == 0; ++k)
    name = std::string(base) + "-" + std::to_string(k) + ".jpg";
  if (Status w = WriteFileDurably(m.spool_fd.get(), m.spool_name, name, jpeg); !w.ok()) {
    if (w.code() == Code::kUnavailable) last_refusal_ = Refusal::kDiskFull;
    return w;
  }
  auto record = [&] {
    Stmt& ins = *m.insert;
    ins.Bind(1, static_cast<std::int64_t>(r.segment))
        .Bind(2, static_cast<std::int64_t>(r.seq))
        .Bind(3, r.captured_at_ms)
        .Bind(4, r.value)
        .Bind(5, r.tntk)
        .Bind(6, r.mmd)
        .Bind(7, r.dynamics)
        .Bind(8, r.w_s)
        .Bind(9, std::string(kSpoolDir) + "/" + name)
        .Bind(10, static_cast<std::int64_t>(jpeg.size()))
        .BindNull(11);
    return ins.Run("recording " + name);
  };
  Status s = record();
  if (s.code() == Code::kUnavailable) {
    // The JPEG fitted, its row did not: the disk is full. The reserve is
    // there for the database (docs/store-schema.md, "A full disk"), so the
    // frame is recorded in its room; last_refusal() tells the caller to
    // pause selection.
    last_refusal_ = Refusal::kDiskFull;
    if (m.reserve.Release()) s = record();
  }
  // Still not recorded: the file is durable, and the next start adopts it.
  if (!s.ok()) return s;
  spool_bytes_ += jpeg.size();
  return static_cast<std::int64_t>(sqlite3_last_insert_rowid(m.db.get()));
}

Status Store::SaveReference(std::size_t dim, const std::vector<double>& rows) {
  auto st =
      Stmt::Prepare(impl_->db.get(),
                    "INSERT OR REPLACE INTO reference (id, dim, rows, data) VALUES (1, ?, ?, ?)");
  if (!st.ok()) return st.status();
  std::span<const std::uint8_t> blob(reinterpret_cast<const std::uint8_t*>(rows.data()),
                                     rows.size() * sizeof(double));
  st->Bind(1, static_cast<std::int64_t>(dim))
      .Bind(2, static_cast<std::int64_t>(rows.size() / dim))
      .Bind(3, blob);
  return st->Run("saving the FL-MMD reference");
}

Status Store::LoadReference(std::size_t dim, std::vector<double>& rows) {
  std::size_t saved_dim = 0;
  Status s = ReadReferenceRow(impl_->db.get(), saved_dim, rows);
  if (s.code() == Code::kNotFound || (s.ok() && saved_dim != dim)) {
    rows.clear();  // none saved, or saved for another width
    return Status::Ok();
  }
  return s;
}

Status ReadSavedReference(const std::string& dir, std::size_t& dim, std::vector<double>& rows) {
  const std::string path = dir + "/" + kDbName;
  sqlite3* raw = nullptr;
  int rc = sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX, nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) return SqliteError(raw, rc, "cannot open '" + path + "'");
  sqlite3_busy_timeout(raw, 5000);
  return ReadReferenceRow(raw, dim, rows);
}

const char* FrameStateName(FrameState s) {
  switch (s) {
    case FrameState::kPending:
      return "pending";
    case FrameState::kUploading:
      return "uploading";
    case FrameState::kLabeled:
      return "labeled";
    case FrameState::kFailed:
      return "failed";
  }
  return "failed";
}

std::optional<FrameState> ParseFrameState(std::string_view name) {
  for (FrameState s :
       {FrameState::kPending, FrameState::kUploading, FrameState::kLabeled, FrameState::kFailed})
    if (name == FrameStateName(s)) return s;
  return std::nullopt;
}

Result<std::vector<StoredFrame>> Store::List() {
  const std::string sql = std::string("SELECT ") + kFrameRowColumns + " FROM frames ORDER BY id";
  FS_ASSIGN_OR_RETURN(auto st, Stmt::Prepare(impl_->db.get(), sql.c_str()));
  std::vector<StoredFrame> out;
  while (true) {
    FS_ASSIGN_OR_RETURN(auto more, st.Step("listing frames"));
    if (!more) break;
    FS_ASSIGN_OR_RETURN(auto frame, ReadFrameRow(st));
    out.push_back(std::move(frame));
  }
  return out;
}

}  // namespace framescope::store
