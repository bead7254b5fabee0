// Private: one label as the store reads it, from six columns of a statement
// in the labels table's order, starting at `first`:
//   class, score, x1, y1, x2, y2
// (docs/store-schema.md). The values were written from a Box's floats, so
// reading them back as floats is exact.
#pragma once

#include "framescope/store/upload_queue.h"
#include "sqlite.h"

namespace framescope::store {

inline Label LabelFromColumns(const Stmt& st, int first) {
  Label l;
  l.class_id = static_cast<std::int32_t>(st.Int(first));
  l.score = static_cast<float>(st.Real(first + 1));
  l.x1 = static_cast<float>(st.Real(first + 2));
  l.y1 = static_cast<float>(st.Real(first + 3));
  l.x2 = static_cast<float>(st.Real(first + 4));
  l.y2 = static_cast<float>(st.Real(first + 5));
  return l;
}

}  // namespace framescope::store
