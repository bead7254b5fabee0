#include "framescope/evaluation/footage.h"

#include <cstdlib>

namespace framescope::evaluation {

Result<Footage> OpenFootage(const std::string& video, const std::string& images,
                            const std::string& config_path, std::string models_dir) {
  Footage f;
  if (models_dir.empty()) {
    const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
    models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
  }
  f.models_dir = std::move(models_dir);
  if (!config_path.empty()) {
    FS_ASSIGN_OR_RETURN(auto loaded, config::LoadFile(config_path));
    f.config = loaded;
  }
  f.config.camera.source = video.empty() ? "images:" + images : "file:" + video;
  f.config.camera.pace = config::Pace::kMax;
  f.config.camera.at_end = config::AtEnd::kExit;
  FS_ASSIGN_OR_RETURN(auto source, hal::OpenSource(f.config.camera));
  f.source = std::move(source);
  return f;
}

}  // namespace framescope::evaluation
