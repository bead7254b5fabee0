#include "framescope/hal/source.h"

#include "image_dir_source.h"
#include "v4l2_source.h"
#include "video_file_source.h"

namespace framescope::hal {

Result<std::unique_ptr<Source>> OpenSource(const config::CameraConfig& config,
                                           const SourceOptions& options) {
  const std::string& s = config.source;
  if (s.rfind("file:", 0) == 0) return VideoFileSource::Open(s.substr(5), config);
  if (s.rfind("images:", 0) == 0) return ImageDirSource::Open(s.substr(7), config);
  if (s.rfind("v4l2:", 0) == 0) return V4l2Source::Open(s.substr(5), config, options);
  return InvalidArgument("camera.source = \"" + s +
                         "\": must be \"file:PATH\", \"images:DIR\" or \"v4l2:DEVICE\"");
}

}  // namespace framescope::hal
