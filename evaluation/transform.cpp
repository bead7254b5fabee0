#include "framescope/evaluation/transform.h"

#include <cmath>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace framescope::scenario {
namespace {

constexpr double kHazeGrey = 180;

bool Number(const std::string& s, double& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return *end == '\0' && std::isfinite(out);
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t at = s.find(sep, start);
    out.push_back(s.substr(start, at == std::string::npos ? std::string::npos : at - start));
    if (at == std::string::npos) return out;
    start = at + 1;
  }
}

}  // namespace

Result<Transform> Transform::Parse(const std::string& text) {
  Transform t;
  t.text_ = text;
  if (text.empty()) return t;
  const auto steps = Split(text, ',');
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const std::string& step = steps[i];
    auto fail = [&](const std::string& why) {
      return InvalidArgument("transform '" + step + "' (step " + std::to_string(i + 1) + " of \"" +
                             text + "\"): " + why);
    };
    const std::size_t colon = step.find(':');
    if (colon == std::string::npos)
      return fail(
          "expected name:value, with name gain, gamma, noise, haze, blur, jpeg, tint, rain, crop "
          "or flip");
    const std::string name = step.substr(0, colon), arg = step.substr(colon + 1);
    Step s{};
    double v = 0;
    if (name == "tint") {
      const auto parts = Split(arg, '/');
      if (parts.size() != 3) return fail("tint needs three gains B/G/R, e.g. tint:1.1/1/0.8");
      for (int c = 0; c < 3; ++c)
        if (!Number(parts[c], s.value[c]) || s.value[c] < 0)
          return fail("tint gains must be numbers >= 0");
      s.kind = Kind::kTint;
    } else if (name == "crop") {
      const auto parts = Split(arg, '/');
      if (parts.size() != 4) return fail("crop needs X/Y/W/H as fractions, e.g. crop:0.5/0/0.5/1");
      for (int c = 0; c < 4; ++c)
        if (!Number(parts[c], s.value[c]) || s.value[c] < 0 || s.value[c] > 1)
          return fail("crop fractions must be in [0, 1]");
      if (s.value[2] <= 0 || s.value[3] <= 0 || s.value[0] + s.value[2] > 1 + 1e-9 ||
          s.value[1] + s.value[3] > 1 + 1e-9)
        return fail("crop region must be inside the frame and not empty (X + W <= 1, Y + H <= 1)");
      s.kind = Kind::kCrop;
    } else if (name == "flip") {
      if (arg != "h" && arg != "v") return fail("flip needs h (left-right) or v (top-bottom)");
      s.kind = Kind::kFlip;
      s.value[0] = arg == "h" ? 1 : 0;
    } else if (!Number(arg, v)) {
      return fail(name + " needs a number");
    } else if (name == "gain" || name == "gamma") {
      if (v <= 0) return fail(name + " needs a number > 0");
      s.kind = name == "gain" ? Kind::kGain : Kind::kGamma;
    } else if (name == "noise" || name == "blur") {
      if (v < 0) return fail(name + " needs a sigma >= 0");
      s.kind = name == "noise" ? Kind::kNoise : Kind::kBlur;
    } else if (name == "haze") {
      if (v < 0 || v > 1) return fail("haze needs an amount in [0, 1]");
      s.kind = Kind::kHaze;
    } else if (name == "rain") {
      if (v < 0 || v > 100) return fail("rain needs a density in [0, 100] streaks per 10,000 px");
      s.kind = Kind::kRain;
    } else if (name == "jpeg") {
      if (v < 1 || v > 100 || v != std::floor(v)) return fail("jpeg needs a quality 1..100");
      s.kind = Kind::kJpeg;
    } else {
      return fail("unknown step '" + name +
                  "' (known: gain, gamma, noise, haze, blur, jpeg, tint, rain, crop, flip)");
    }
    if (s.kind != Kind::kTint && s.kind != Kind::kCrop && s.kind != Kind::kFlip) s.value[0] = v;
    t.steps_.push_back(s);
  }
  return t;
}

Transform Transform::Geometric() const {
  Transform g;
  const auto texts = Split(text_, ',');
  for (std::size_t i = 0; i < steps_.size(); ++i) {
    if (steps_[i].kind != Kind::kCrop && steps_[i].kind != Kind::kFlip) continue;
    g.steps_.push_back(steps_[i]);
    g.text_ += (g.text_.empty() ? "" : ",") + texts[i];
  }
  return g;
}

Status Transform::Apply(cv::Mat& bgr, std::mt19937_64& rng) const {
  if (bgr.type() != CV_8UC3) return InvalidArgument("transform: the frame is not 8-bit BGR");
  for (const Step& s : steps_) {
    switch (s.kind) {
      case Kind::kGain:
        bgr.convertTo(bgr, CV_8UC3, s.value[0]);
        break;
      case Kind::kGamma: {
        cv::Mat lut(1, 256, CV_8U);
        for (int i = 0; i < 256; ++i)
          lut.at<std::uint8_t>(i) =
              cv::saturate_cast<std::uint8_t>(255.0 * std::pow(i / 255.0, s.value[0]));
        cv::LUT(bgr, lut, bgr);
        break;
      }
      case Kind::kNoise: {
        if (s.value[0] == 0) break;
        cv::Mat noise(bgr.size(), CV_16SC3);
        std::normal_distribution<double> n(0, s.value[0]);
        for (int y = 0; y < noise.rows; ++y) {
          auto* row = noise.ptr<std::int16_t>(y);
          for (int x = 0; x < noise.cols * 3; ++x)
            row[x] = cv::saturate_cast<std::int16_t>(std::lround(n(rng)));
        }
        cv::Mat wide;
        bgr.convertTo(wide, CV_16SC3);
        wide += noise;
        wide.convertTo(bgr, CV_8UC3);
        break;
      }
      case Kind::kHaze:
        bgr.convertTo(bgr, CV_8UC3, 1 - s.value[0], kHazeGrey * s.value[0]);
        break;
      case Kind::kBlur:
        if (s.value[0] > 0) cv::GaussianBlur(bgr, bgr, cv::Size(0, 0), s.value[0]);
        break;
      case Kind::kJpeg: {
        std::vector<std::uint8_t> jpeg;
        if (!cv::imencode(".jpg", bgr, jpeg,
                          {cv::IMWRITE_JPEG_QUALITY, static_cast<int>(s.value[0])}))
          return Internal("transform: JPEG encode failed");
        bgr = cv::imdecode(jpeg, cv::IMREAD_COLOR);
        break;
      }
      case Kind::kTint: {
        cv::multiply(bgr, cv::Scalar(s.value[0], s.value[1], s.value[2]), bgr);
        break;
      }
      case Kind::kRain: {
        // Streaks are drawn on a black layer and added, so they brighten
        // what is under them (and saturate) rather than paint it over.
        const double area = static_cast<double>(bgr.rows) * bgr.cols;
        const auto streaks = static_cast<long>(std::lround(s.value[0] * area / 10000));
        if (streaks == 0) break;
        cv::Mat layer(bgr.size(), CV_8UC3, cv::Scalar::all(0));
        std::uniform_int_distribution<int> x(0, bgr.cols - 1), y(0, bgr.rows - 1), len(8, 20);
        const double slant = std::tan(15.0 * CV_PI / 180);
        for (long i = 0; i < streaks; ++i) {
          const cv::Point a(x(rng), y(rng));
          const int l = len(rng);
          const cv::Point b(a.x + static_cast<int>(std::lround(l * slant)), a.y + l);
          cv::line(layer, a, b, cv::Scalar::all(70), 1, cv::LINE_8);
        }
        cv::add(bgr, layer, bgr);
        break;
      }
      case Kind::kCrop: {
        const int x0 = static_cast<int>(std::lround(s.value[0] * bgr.cols));
        const int y0 = static_cast<int>(std::lround(s.value[1] * bgr.rows));
        const int w = std::max(
            1, std::min(bgr.cols - x0, static_cast<int>(std::lround(s.value[2] * bgr.cols))));
        const int h = std::max(
            1, std::min(bgr.rows - y0, static_cast<int>(std::lround(s.value[3] * bgr.rows))));
        if (x0 >= bgr.cols || y0 >= bgr.rows) return InvalidArgument("transform: empty crop");
        bgr = bgr(cv::Rect(x0, y0, w, h)).clone();
        break;
      }
      case Kind::kFlip:
        cv::flip(bgr, bgr, s.value[0] == 1 ? 1 : 0);
        break;
    }
  }
  return Status::Ok();
}

}  // namespace framescope::scenario
