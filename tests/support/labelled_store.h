// Test helper: a real store in a fresh directory, with frames selected and
// labelled through the real UploadQueue, and model versions through the
// real ModelRegistry: what the learning loop and retention read.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "framescope/store/model_registry.h"
#include "framescope/store/store.h"
#include "framescope/store/upload_queue.h"
#include "temp_dir.h"

namespace framescope::testing {

// n bytes that Store reconciliation takes for a complete JPEG (SOI, EOI).
// REQUIRES: n >= 4.
inline std::vector<std::uint8_t> FakeJpeg(std::size_t n, std::uint8_t fill = 0x22) {
  std::vector<std::uint8_t> j(n, fill);
  if (std::uint8_t* p = j.data(); p != nullptr && n >= 4)  // says so to GCC's -O3 checks
    p[0] = 0xFF, p[1] = 0xD8, p[n - 2] = 0xFF, p[n - 1] = 0xD9;
  return j;
}

struct LabelledStore {
  TempDir dir;
  std::unique_ptr<store::Store> store;
  std::unique_ptr<store::UploadQueue> queue;
  std::unique_ptr<store::ModelRegistry> models;
  std::uint64_t next_seq = 0;
  std::int64_t next_captured_at_ms = 1700000000000;  // one millisecond per frame
  std::size_t jpeg_bytes = 300;
  // When set, every frame stores these bytes (a real JPEG, for tests that
  // read its size as the learning loop does) instead of a FakeJpeg.
  std::vector<std::uint8_t> jpeg;

  explicit LabelledStore(std::int64_t quota_bytes = std::int64_t{1} << 30) {
    config::StoreConfig c;
    c.dir = dir.path();
    c.quota_bytes = quota_bytes;
    auto s = store::Store::Open(c);
    EXPECT_TRUE(s.ok()) << s.status().message();
    store = std::move(s).value();
    auto q = store::UploadQueue::Open(dir.path());
    EXPECT_TRUE(q.ok());
    queue = std::move(q).value();
    auto m = store::ModelRegistry::Open(dir.path());
    EXPECT_TRUE(m.ok()) << m.status().message();
    models = std::move(m).value();
  }

  // Selects n frames (values value0, value0 - 1, ...), left pending.
  // Returns their ids.
  std::vector<std::int64_t> Select(int n, double value0) {
    std::vector<std::int64_t> ids;
    for (int i = 0; i < n; ++i) {
      store::FrameRecord r{1, next_seq++, next_captured_at_ms++, value0 - i, 1, 1, 0.1, 1};
      auto id = store->AddSelected(
          r, jpeg.empty() ? FakeJpeg(jpeg_bytes, static_cast<std::uint8_t>(next_seq)) : jpeg);
      EXPECT_TRUE(id.ok()) << id.status().message();
      if (id.ok()) ids.push_back(*id);
    }
    return ids;
  }

  // Selects n frames and labels them in one upload: the k-th gets k boxes.
  // Returns the upload id.
  std::int64_t LabelBatch(int n, double value0) {
    Select(n, value0);
    auto claimed = queue->Claim(static_cast<std::size_t>(n));
    EXPECT_TRUE(claimed.ok());
    std::vector<store::FrameOutcome> outcomes;
    int k = 0;
    for (const auto& f : *claimed) {
      store::FrameOutcome o{f.id, store::Outcome::kLabeled, {}, ""};
      for (int b = 0; b < k; ++b)
        o.labels.push_back(
            {0, 0.9f, 10.0f * static_cast<float>(b), 0, 10.0f * static_cast<float>(b) + 5, 20});
      ++k;
      outcomes.push_back(o);
    }
    store::UploadRecord u{1700000000000, 100, 10, 5, 200, "oracle-1", ""};
    auto id = queue->Finish(u, outcomes);
    EXPECT_TRUE(id.ok());
    return *id;
  }
};

// A candidate version that closes phase `phase` at `last_upload`.
inline store::ModelRecord Candidate(std::int64_t phase, std::int64_t last_upload,
                                    std::int64_t parent = 0) {
  store::ModelRecord r;
  r.created_at_ms = 1700000000000 + phase;
  r.parent = parent;
  r.phase = phase;
  r.dir = "models/phase-" + std::to_string(phase) + "-" + std::to_string(last_upload);
  r.last_upload_id = last_upload;
  r.train_frames = 10;
  r.map50 = 0.5;
  return r;
}

}  // namespace framescope::testing
