#include "framescope/oracle/detector.h"

#include <openssl/evp.h>

#include <algorithm>
#include <fstream>
#include <opencv2/dnn.hpp>
#include <opencv2/imgcodecs.hpp>

#include "framescope/base/boxes.h"
#include "framescope/base/hex.h"
#include "framescope/base/jpeg_size.h"

namespace framescope::oracle {
namespace {

constexpr int kInput = 512;
constexpr int kGrid = 128;
constexpr int kStride = kInput / kGrid;
constexpr int kClasses = 80;

Result<std::string> Sha256Hex(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFound("'" + path + "': cannot read");
  std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx(EVP_MD_CTX_new(), &EVP_MD_CTX_free);
  if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1)
    return Internal("sha256: cannot initialise");
  std::vector<char> buf(1 << 16);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (in.gcount() > 0)
      EVP_DigestUpdate(ctx.get(), buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx.get(), md, &len);
  return LowerHex(std::span<const std::uint8_t>(md, len));
}

}  // namespace

class Detector::Impl {
 public:
  DetectorOptions options;
  cv::dnn::Net net;
  std::vector<cv::Mat> outs;
  std::vector<Detection> candidates;
};

Detector::Detector(std::unique_ptr<Impl> impl, std::string version)
    : impl_(std::move(impl)), version_(std::move(version)) {}
Detector::~Detector() = default;

Result<std::unique_ptr<Detector>> Detector::Load(const DetectorOptions& options) {
  std::string version = options.version;
  if (version.empty()) {
    auto sha = Sha256Hex(options.model_path);
    if (!sha.ok()) return sha.status().WithContext("detector");
    version = "centernet-mbv3-" + sha->substr(0, 12);
  }
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  try {
    impl->net = cv::dnn::readNetFromONNX(options.model_path);
  } catch (const cv::Exception& e) {
    return Corrupt("detector: '" + options.model_path +
                   "' is not a loadable ONNX model: " + e.what());
  }
  if (impl->net.empty()) return Corrupt("detector: '" + options.model_path + "': empty network");
  impl->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  return std::unique_ptr<Detector>(new Detector(std::move(impl), std::move(version)));
}

float Iou(const Detection& a, const Detection& b) {
  return BoxIou(a, b);
}

std::vector<Detection> Detector::Detect(const cv::Mat& bgr) {
  Impl& m = *impl_;
  const DetectorOptions& o = m.options;
  m.net.setInput(cv::dnn::blobFromImage(bgr, 1.0, cv::Size(kInput, kInput), cv::Scalar(),
                                        /*swapRB=*/true, /*crop=*/false));
  m.net.forward(m.outs, std::vector<cv::String>{"keypoints", "wh"});
  const cv::Mat& heat = m.outs[0];  // [1, 80, 128, 128]
  const cv::Mat& wh = m.outs[1];    // [1, 4, 128, 128]
  m.candidates.clear();
  for (int c = 0; c < kClasses; ++c) {
    const float* h = heat.ptr<float>(0, c);
    for (int y = 0; y < kGrid; ++y)
      for (int x = 0; x < kGrid; ++x) {
        const float v = h[y * kGrid + x];
        if (v < o.score_threshold) continue;
        bool peak = true;  // 3x3 max-pool equality, as CenterNet's decoder
        for (int dy = -1; dy <= 1 && peak; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int yy = y + dy, xx = x + dx;
            if (yy < 0 || xx < 0 || yy >= kGrid || xx >= kGrid || (dy == 0 && dx == 0)) continue;
            if (h[yy * kGrid + xx] > v) {
              peak = false;
              break;
            }
          }
        if (!peak) continue;
        const int i = y * kGrid + x;
        Detection d;
        d.class_id = c;
        d.score = v;
        d.x1 = static_cast<float>(x * kStride) - wh.ptr<float>(0, 0)[i];
        d.y1 = static_cast<float>(y * kStride) - wh.ptr<float>(0, 1)[i];
        d.x2 = static_cast<float>(x * kStride) + wh.ptr<float>(0, 2)[i];
        d.y2 = static_cast<float>(y * kStride) + wh.ptr<float>(0, 3)[i];
        m.candidates.push_back(d);
      }
  }
  std::sort(m.candidates.begin(), m.candidates.end(),
            [](const Detection& a, const Detection& b) { return a.score > b.score; });
  if (m.candidates.size() > static_cast<std::size_t>(o.max_detections))
    m.candidates.resize(static_cast<std::size_t>(o.max_detections));
  const float sx = static_cast<float>(bgr.cols) / kInput;
  const float sy = static_cast<float>(bgr.rows) / kInput;
  const auto w = static_cast<float>(bgr.cols), hgt = static_cast<float>(bgr.rows);
  std::vector<Detection> out;
  for (Detection d : m.candidates) {
    d.x1 = std::clamp(d.x1 * sx, 0.0f, w);
    d.x2 = std::clamp(d.x2 * sx, 0.0f, w);
    d.y1 = std::clamp(d.y1 * sy, 0.0f, hgt);
    d.y2 = std::clamp(d.y2 * sy, 0.0f, hgt);
    if (d.x2 <= d.x1 || d.y2 <= d.y1) continue;
    out.push_back(d);
  }
  // `out` is best first; max_detections already applied before NMS.
  ClassWiseNms(out, o.nms_iou, out.size());
  return out;
}

Result<std::vector<Detection>> Detector::DetectEncoded(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < 4 || bytes[0] != 0xFF || bytes[1] != 0xD8)
    return Corrupt("not a JPEG (" + std::to_string(bytes.size()) + " bytes, no SOI marker)");
  if (auto size = CheckedJpegSize(bytes, impl_->options.max_image_pixels); !size.ok())
    return size.status();
  cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8U, const_cast<std::uint8_t*>(bytes.data()));
  cv::Mat img;
  try {
    img = cv::imdecode(raw, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return Corrupt(std::string("cannot decode the image: ") + e.what());
  }
  if (img.empty())
    return Corrupt("not a decodable image (" + std::to_string(bytes.size()) + " bytes)");
  return Detect(img);
}

}  // namespace framescope::oracle
