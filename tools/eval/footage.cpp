#include "footage.h"

#include <cstdlib>

namespace framescope::tools {

Result<Footage> OpenFootage(const std::string& video, const std::string& images,
                            const std::string& config_path, std::string models_dir) {
  Footage f;
  if (models_dir.empty()) {
    const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
    models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
  }
  f.models_dir = std::move(models_dir);
  if (!config_path.empty()) {
    auto loaded = config::LoadFile(config_path);
    if (!loaded.ok()) return loaded.status();
    f.config = *loaded;
  }
  f.config.camera.source = video.empty() ? "images:" + images : "file:" + video;
  f.config.camera.pace = "max";
  f.config.camera.at_end = "exit";
  auto source = hal::OpenSource(f.config.camera);
  if (!source.ok()) return source.status();
  f.source = std::move(source).value();
  return f;
}

}  // namespace framescope::tools
