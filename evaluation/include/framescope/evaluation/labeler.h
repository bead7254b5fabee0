// Oracle labels for the evaluation, through the vehicle's own OIP client
// (oracle/client.h), cached per frame content: CACHE/labels/AB/SHA256.json
// holds the boxes the oracle returned for the JPEG whose SHA-256 is SHA256,
// with that frame's share of the bytes its request measured on the wire. A
// frame any arm, scenario or earlier run has had labelled is never sent
// again. (Labels from another oracle are not told apart: use another
// --cache for another oracle.)
//
// Misses go out in batches of batch_frames over `connections` clients at
// once (the oracle runs one request per worker); a batch the oracle cannot
// take now (kUnavailable) is retried at most 5 times, 1 s apart; any other
// failure, or an image the oracle refuses, is an error naming the frame.
// Thread-safety: one thread calls Label (it runs its own client threads).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/evaluation/progress.h"
#include "framescope/learning/box.h"
#include "framescope/oracle/client.h"

namespace framescope::evaluation {

struct FrameLabels {
  std::vector<learning::Box> boxes;  // every class the oracle returned
  // This frame's share of its request's measured bytes: up in proportion to
  // its JPEG's size, down evenly over the batch.
  std::int64_t bytes_up = 0, bytes_down = 0;
};

struct LabelerOptions {
  // Called once, at the first frame the cache does not have: gives the
  // client options (and may start the oracle). A run that finds every
  // label in the cache never calls it.
  std::function<Result<oracle::ClientOptions>()> connect;
  int batch_frames = 16;
  int connections = 2;
};

class Labeler {
 public:
  Labeler(LabelerOptions options, std::string cache_dir);
  // Labels of each JPEG file, in order.
  Result<std::vector<FrameLabels>> Label(const std::vector<std::string>& jpeg_paths,
                                         Progress& progress);
  // Frames sent to the oracle (not found in the cache) so far.
  std::uint64_t sent() const { return sent_; }
  // The oracle model that labelled (from its replies, else from the cache).
  const std::string& oracle_version() const { return version_; }

 private:
  LabelerOptions options_;
  std::string cache_dir_;
  std::uint64_t sent_ = 0;
  std::string version_;
  std::optional<oracle::ClientOptions> client_;
};

}  // namespace framescope::evaluation
