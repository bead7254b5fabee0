// Private: one frames row as Store::List and StoreView::Newest read it,
// from a statement whose columns start with
//   id, segment, seq, captured_at, value, tntk, mmd, dynamics, w_s, state,
//   jpeg_path, jpeg_bytes
// (docs/store-schema.md). jpeg_path is as stored: relative to store.dir.
#pragma once

#include "framescope/store/store.h"
#include "sqlite.h"

namespace framescope::store {

inline constexpr const char* kFrameRowColumns =
    "id, segment, seq, captured_at, value, tntk, mmd, dynamics, w_s, state, jpeg_path, "
    "jpeg_bytes";

// A state the schema's CHECK does not allow is a corrupt database.
inline Result<StoredFrame> ReadFrameRow(const Stmt& st) {
  StoredFrame f;
  f.id = st.Int(0);
  f.record.segment = static_cast<std::uint64_t>(st.Int(1));
  f.record.seq = static_cast<std::uint64_t>(st.Int(2));
  f.record.captured_at_ms = st.Int(3);
  f.record.value = st.Real(4);
  f.record.tntk = st.Real(5);
  f.record.mmd = st.Real(6);
  f.record.dynamics = st.Real(7);
  f.record.w_s = st.Real(8);
  const std::string state = st.Text(9);
  const auto parsed = ParseFrameState(state);
  if (!parsed) return Corrupt("frames: row " + std::to_string(f.id) + " has state '" + state + "'");
  f.state = *parsed;
  f.jpeg_path = st.Text(10);
  f.jpeg_bytes = st.Int(11);
  return f;
}

}  // namespace framescope::store
