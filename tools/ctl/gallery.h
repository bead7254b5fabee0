// framescopectl gallery: a static HTML page of what the vehicle chose to
// send (docs/operations.md, "What was sent"): the newest selected frames
// as thumbnails with the oracle's boxes, each frame's value, state and
// time, and a plot of value over time. Reads the store through a
// read-only StoreView, so it runs beside the daemon.
#pragma once

#include <cstddef>
#include <string>

#include "framescope/base/status.h"

namespace framescope::ctl {

struct GalleryOptions {
  std::string store_dir;  // store.dir
  std::string out_dir;    // created if missing; index.html and thumbs/ in it
  std::size_t frames = 100;
  int thumbnail_width = 320;
};

struct GallerySummary {
  std::size_t frames = 0, labelled = 0, unreadable = 0;
};

// Writes out_dir/index.html and one out_dir/thumbs/ID.jpg per frame whose
// JPEG decodes (one that does not is shown as such, not skipped). Errors
// name the file at fault.
Result<GallerySummary> WriteGallery(const GalleryOptions& options);

}  // namespace framescope::ctl
