#include "framescope/store/store_view.h"

#include "frame_row.h"
#include "label_row.h"
#include "sqlite.h"

namespace framescope::store {

struct StoreView::Impl {
  std::string dir;
  DbHandle db;
};

StoreView::StoreView(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
StoreView::~StoreView() = default;

Result<std::unique_ptr<StoreView>> StoreView::Open(const std::string& dir) {
  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  FS_ASSIGN_OR_RETURN(auto db,
                      OpenMigrated(dir, Store::kSchemaVersion, "store view", Access::kReadOnly));
  impl->db = std::move(db);
  return std::unique_ptr<StoreView>(new StoreView(std::move(impl)));
}

Result<std::vector<ViewedFrame>> StoreView::Newest(std::size_t limit) {
  sqlite3* db = impl_->db.get();
  const std::string sql =
      std::string("SELECT ") + kFrameRowColumns + " FROM frames ORDER BY id DESC LIMIT ?";
  auto frames = Stmt::Prepare(db, sql.c_str());
  if (!frames.ok()) return frames.status();
  auto labels = Stmt::Prepare(db,
                              "SELECT class, score, x1, y1, x2, y2 FROM labels WHERE frame_id = ? "
                              "ORDER BY id");
  if (!labels.ok()) return labels.status();
  frames->Bind(1, static_cast<std::int64_t>(limit));
  std::vector<ViewedFrame> out;
  while (true) {
    FS_ASSIGN_OR_RETURN(auto more, frames->Step("store view: reading frames"));
    if (!more) break;
    FS_ASSIGN_OR_RETURN(auto read, ReadFrameRow(*frames));
    const StoredFrame& stored = read;
    ViewedFrame f;
    f.id = stored.id;
    f.record = stored.record;
    f.state = stored.state;
    f.jpeg_path = impl_->dir + "/" + stored.jpeg_path;
    f.jpeg_bytes = stored.jpeg_bytes;
    labels->Reset();
    labels->Bind(1, f.id);
    while (true) {
      FS_ASSIGN_OR_RETURN(auto row, labels->Step("store view: reading labels"));
      if (!row) break;
      f.labels.push_back(LabelFromColumns(*labels, 0));
    }
    out.push_back(std::move(f));
  }
  return out;
}

}  // namespace framescope::store
