// Camera sources. A Source delivers frames into caller-owned Frame objects
// (pool slots), so the capture loop allocates nothing per frame.
//
// Read() outcomes:
//   ok                 a frame was written into `frame`
//   kCorrupt           a frame could not be decoded; skipped and counted, try again
//   kUnavailable       nothing now (idle at end, device gone); try again later
//   kEndOfStream       the source is finished (at_end = "exit")
//   anything else      fatal for this source
// Open errors (missing file, unreadable folder) are returned by Open.
//
// Thread-safety: a Source is used by one thread (the capture thread).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/hal/frame.h"

namespace framescope::hal {

struct SourceCounters {
  std::uint64_t delivered = 0;
  std::uint64_t corrupt = 0;  // frames that could not be decoded, skipped
  std::uint64_t loops = 0;
  std::uint64_t dropped = 0;   // frames the driver dropped (gaps in its sequence numbers)
  std::uint64_t lost = 0;      // times the device was lost (unplugged, stopped delivering)
  std::uint64_t reopened = 0;  // times it came back
};

class Source {
 public:
  virtual ~Source() = default;
  virtual Status Read(Frame& frame) = 0;
  // Like Read, for a frame that will not be scored (valuation.score_every,
  // or no free slot): a camera dequeues and counts it without decoding.
  // `scratch` may receive the pixels anyway (a file must be decoded).
  virtual Status Skip(Frame& scratch) { return Read(scratch); }
  // The size of the frames Read delivers (for sizing pool slots).
  virtual cv::Size frame_size() const = 0;
  // Frames per second of the source's timeline.
  virtual double fps() const = 0;
  // Frames the source expects to deliver before its end, 0 when unknown or
  // endless (for progress reports only).
  virtual std::uint64_t frames_expected() const { return 0; }
  virtual const SourceCounters& counters() const = 0;
  // A human-readable name for logs ("file:/path/video.avi").
  virtual const std::string& name() const = 0;
  // What was negotiated, for the start-up log line ("YUYV 640x360 at 30
  // fps granted, ..."); empty for files.
  virtual std::string description() const { return {}; }
  // Why the device was lost the last time counters().lost went up.
  virtual std::string last_loss() const { return {}; }
};

// Options the rest of the daemon decides for the source.
struct SourceOptions {
  // The smallest decoded size the consumer needs (the backbone's input):
  // MJPEG cameras decode straight to the smallest DCT-scaled size at least
  // this large. {0, 0}: full size.
  cv::Size min_decode_size{0, 0};
};

// Opens camera.source with the camera settings of `config`.
Result<std::unique_ptr<Source>> OpenSource(const config::CameraConfig& config,
                                           const SourceOptions& options = {});

}  // namespace framescope::hal
