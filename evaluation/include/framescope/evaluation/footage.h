// What framescope-eval's footage commands (profile build, bootstrap) share:
// the config (--config or the built-in defaults), the models directory
// (--models-dir, else $FRAMESCOPE_MODELS_DIR, else the installed models) and
// the recording opened as a camera source at pace "max" that ends.
#pragma once

#include <memory>
#include <string>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/hal/source.h"

namespace framescope::evaluation {

struct Footage {
  config::Config config;  // camera.source set to the recording
  std::string models_dir;
  std::unique_ptr<hal::Source> source;
};

// Exactly one of `video` and `images` is non-empty (the caller checks).
Result<Footage> OpenFootage(const std::string& video, const std::string& images,
                            const std::string& config_path, std::string models_dir);

}  // namespace framescope::evaluation
