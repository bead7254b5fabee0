#include "framescope/store/store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <memory>
#include <optional>
#include <string_view>

#include "disk_reserve.h"
#include "frame_row.h"
#include "framescope/base/durable_file.h"
#include "schema.h"
#include "spool_dir.h"
#include "sqlite.h"
#include "store_impl.h"

namespace framescope::store {
namespace {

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

  FS_RETURN_IF_ERROR(MigrateSchema(db, key));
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