#include "framescope/base/version.h"

namespace framescope {

const char* Version() {
  return FRAMESCOPE_VERSION;
}

}  // namespace framescope
