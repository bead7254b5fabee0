// libFuzzer target for the oracle's wire parsers: the binary tensor
// extension header, the JSON, the BYTES framing and base64, on both the
// server's side (requests) and the vehicle's (responses), and the JPEG
// header check the oracle runs on every image before decoding it.
//
// Input layout: byte 0 picks what is parsed and whether an
// Inference-Header-Content-Length is sent; bytes 1-2 give that length
// (little-endian); the rest is the body. Properties checked beyond "no
// crash, no sanitizer report": a request that parses re-encodes to one that
// parses to the same images; base64 decoding is stable under re-encoding.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "framescope/base/jpeg_size.h"
#include "framescope/oracle/oip.h"

using namespace framescope::oracle;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 3) return 0;
  const std::uint8_t mode = data[0];
  const std::size_t header_len = data[1] | static_cast<std::size_t>(data[2]) << 8;
  std::string_view body(reinterpret_cast<const char*>(data + 3), size - 3);
  std::string hl = std::to_string(header_len);
  std::optional<std::string_view> header;
  if (mode & 1) header = hl;
  if (mode & 2)
    header = std::string_view(reinterpret_cast<const char*>(data + 3), size - 3 > 8 ? 8 : size - 3);

  switch ((mode >> 2) % 4) {
    case 0: {
      RequestLimits limits;
      limits.max_images = 16;
      limits.max_image_bytes = 4096;
      auto r = ParseInferRequest(body, header, limits);
      if (r.ok()) {
        Encoded e = EncodeInferRequest(r->images, r->binary_output, r->id, r->from);
        std::string l = std::to_string(*e.header_length);
        auto again = ParseInferRequest(e.body, l, limits);
        if (!again.ok() || again->images.size() != r->images.size()) std::abort();
        if (again->from.vehicle_id != r->from.vehicle_id || again->from.camera != r->from.camera)
          std::abort();
        for (std::size_t i = 0; i < r->images.size(); ++i)
          if (!std::equal(r->images[i].begin(), r->images[i].end(), again->images[i].begin(),
                          again->images[i].end()))
            std::abort();
      }
      break;
    }
    case 1: {
      auto r = ParseInferResponse(body, header, 1 + (mode >> 4));
      if (r.ok() && r->errors.size() != 1u + (mode >> 4)) std::abort();
      break;
    }
    case 3: {
      // The oracle's check of an image before decoding (base/jpeg_size.h):
      // what it accepts has a frame header within the limit.
      const auto bytes = std::span<const std::uint8_t>(data + 3, size - 3);
      constexpr std::int64_t kLimit = 1 << 20;
      auto checked = framescope::CheckedJpegSize(bytes, kLimit);
      auto plain = framescope::JpegSize(bytes);
      if (checked.ok() &&
          (!plain.ok() || plain->width != checked->width || plain->height != checked->height ||
           std::int64_t{checked->width} * checked->height > kLimit))
        std::abort();
      break;
    }
    default: {
      auto r = Base64Decode(body);
      // Non-canonical padding bits decode too; what they decode to is stable.
      if (r.ok()) {
        auto again = Base64Decode(Base64Encode(*r));
        if (!again.ok() || *again != *r) std::abort();
      }
      (void)ErrorMessageOf(body);
      break;
    }
  }
  return 0;
}
