// A read-only look at a store, for people (framescopectl gallery): the
// newest frames with their values, states and labels (schema:
// docs/store-schema.md).
//
// Ownership: opens its own read-only SQLite connection to a store that
// Store::Open created; never writes and never creates anything, so it may
// run beside the daemon (WAL: readers never block the spool thread) as any
// user who can read store.dir (root, or the framescope group).
// Thread-safety: one thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/store/store.h"
#include "framescope/store/upload_queue.h"

namespace framescope::store {

struct ViewedFrame {
  std::int64_t id = 0;
  FrameRecord record;
  FrameState state = FrameState::kPending;
  std::string jpeg_path;  // absolute
  std::int64_t jpeg_bytes = 0;
  std::vector<Label> labels;  // the oracle's, once labelled
};

class StoreView {
 public:
  // `dir` is store.dir. Fails, naming the file, when there is no store
  // there or it has another schema version.
  static Result<std::unique_ptr<StoreView>> Open(const std::string& dir);
  ~StoreView();
  StoreView(const StoreView&) = delete;
  StoreView& operator=(const StoreView&) = delete;

  // The `limit` newest frames (highest id first), each with its labels.
  Result<std::vector<ViewedFrame>> Newest(std::size_t limit);

 private:
  struct Impl;
  explicit StoreView(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace framescope::store
