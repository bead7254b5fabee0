// The Open Inference Protocol (KServe v2) messages of the labelling oracle,
// encoded and parsed (the contract: docs/oracle-protocol.md).
//
//   request   one input IMAGES, BYTES, shape [N]: N JPEGs, either in Triton's
//             binary tensor extension (JSON header of
//             Inference-Header-Content-Length bytes, then per image a 4-byte
//             little-endian length and its bytes; the input carries
//             parameters.binary_data_size) or all-JSON with base64 data and
//             parameters.content_type = "base64" (Seldon MLServer's form)
//   response  DETECTIONS, FP32 [M, 7] = (image, class, score, x1, y1, x2, y2)
//             in the original image's pixels; ERRORS, BYTES [N], "" for an
//             image that was labelled, else why it was not; the model version
//             in parameters.MODEL_VERSION. Binary on request, same framing.
//
// Every parser takes untrusted bytes: it checks every length against what is
// there, bounds the JSON nesting depth before parsing (no deep recursion),
// and returns kInvalidArgument (HTTP 400) or kTooLarge (HTTP 413) naming the
// field at fault; it never throws and never reads out of bounds
// (tests/oracle/oip_fuzz.cpp runs it under libFuzzer).
// Thread-safety: free functions on values; reentrant.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "framescope/base/boxes.h"
#include "framescope/base/status.h"

namespace framescope::oracle {

inline constexpr std::string_view kHeaderLengthField = "Inference-Header-Content-Length";
// Bodies above this send "Expect: 100-continue" (the client) so that a
// refusal comes before the body; the reference server reads and discards a
// refused body up to this size before it answers, so that the client sees
// the answer and not a reset (docs/oracle-protocol.md, "Limits and hostile
// clients").
inline constexpr std::size_t kExpectContinueBytes = 1u << 20;
inline constexpr std::string_view kImagesInput = "IMAGES";
inline constexpr std::string_view kDetectionsOutput = "DETECTIONS";
inline constexpr std::string_view kErrorsOutput = "ERRORS";
inline constexpr int kDetectionWidth = 7;

// A box (base/boxes.h) in the pixels of one of the request's images.
struct Detection : Box {
  std::int32_t image = 0;  // index in the request's IMAGES
};

struct RequestLimits {
  std::size_t max_images = 64;
  std::size_t max_image_bytes = 16u << 20;
};

// Who sends a request: request-level parameters "vehicle_id" and "camera"
// (docs/oracle-protocol.md, "Who is calling"), each an identity
// (base/identity.h) or absent ("").
struct RequestIdentity {
  std::string vehicle_id;
  std::string camera;
};

struct InferRequest {
  std::string id;
  RequestIdentity from;
  bool binary_output = false;  // the client asked for binary outputs
  // Views into the body the request was parsed from (binary form) or into
  // `decoded` (base64 form; vectors, so moving the request keeps them valid).
  // The body must outlive the request.
  std::vector<std::span<const std::uint8_t>> images;
  std::vector<std::vector<std::uint8_t>> decoded;
};

struct InferResponse {
  std::string model_name;
  std::string model_version;
  std::string id;
  std::vector<Detection> detections;
  std::vector<std::string> errors;  // one per image; "" = labelled
};

// A message ready to send: the body, and the value of
// Inference-Header-Content-Length when it has a binary part.
struct Encoded {
  std::string body;
  std::optional<std::size_t> header_length;
};

// `header_length` is the raw Inference-Header-Content-Length value, if the
// header was sent.
Result<InferRequest> ParseInferRequest(std::string_view body,
                                       std::optional<std::string_view> header_length,
                                       const RequestLimits& limits);
Encoded EncodeInferRequest(std::span<const std::span<const std::uint8_t>> images,
                           bool binary_output, std::string_view id,
                           const RequestIdentity& from = {});
// The all-JSON, base64 form (small requests, curl).
std::string EncodeInferRequestBase64(std::span<const std::span<const std::uint8_t>> images,
                                     std::string_view id);

Encoded EncodeInferResponse(const InferResponse& response, bool binary);
// `images` is how many images the request carried: every detection must
// name one of them, and ERRORS, when present, must have one entry each.
Result<InferResponse> ParseInferResponse(std::string_view body,
                                         std::optional<std::string_view> header_length,
                                         std::size_t images);

// {"error": "..."}: the OIP error body.
std::string EncodeError(std::string_view message);
// The message of an OIP error body, or the body itself (clipped) if it is not one.
std::string ErrorMessageOf(std::string_view body);

std::string Base64Encode(std::span<const std::uint8_t> bytes);
Result<std::vector<std::uint8_t>> Base64Decode(std::string_view text);

}  // namespace framescope::oracle
