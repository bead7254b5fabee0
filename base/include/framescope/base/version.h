// This build's version: CMake's PROJECT_VERSION, as `--version`,
// framescope_build_info and the oracle's server metadata report it.
#pragma once

namespace framescope {

const char* Version();

}  // namespace framescope
