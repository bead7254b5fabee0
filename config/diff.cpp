#include "schema.h"

namespace framescope::config {

std::vector<KeyChange> Diff(const Config& before, const Config& after) {
  // Ref points into a mutable Config; formatting changes neither copy.
  Config a = before, b = after;
  std::vector<KeyChange> out;
  for (const internal::Key& k : internal::Keys()) {
    std::string va = internal::FormatValue(k.ref(a)), vb = internal::FormatValue(k.ref(b));
    if (va != vb) out.push_back({k.path, std::move(va), std::move(vb)});
  }
  return out;
}

}  // namespace framescope::config
