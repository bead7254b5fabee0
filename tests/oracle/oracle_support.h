// Shared by the oracle tests: vtest.avi frames as JPEGs, and a real oracle
// server on a free loopback port, stopped and joined at scope exit.
#pragma once

#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <thread>
#include <vector>

#include "../support/tls.h"
#include "framescope/oracle/server.h"

namespace framescope::testing {

inline const std::string kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

// Every `step`-th frame of vtest.avi, JPEG-encoded, `count` of them.
inline std::vector<std::vector<std::uint8_t>> VtestJpegs(int count, int step = 50) {
  cv::VideoCapture cap(kVtest);
  std::vector<std::vector<std::uint8_t>> out;
  cv::Mat f;
  for (int i = 0; static_cast<int>(out.size()) < count && cap.read(f); ++i) {
    if (i % step != step / 2) continue;
    std::vector<std::uint8_t> jpeg;
    cv::imencode(".jpg", f, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90});
    out.push_back(std::move(jpeg));
  }
  return out;
}

inline oracle::ServerOptions TestServerOptions(const TestPki& pki) {
  oracle::ServerOptions o;
  o.port = 0;
  o.cert_file = pki.path("server.pem");
  o.key_file = pki.path("server.key");
  o.token = TestPki::token();
  o.workers = 1;
  o.detector.model_path = std::string(FRAMESCOPE_MODELS_DIR) + "/centernet.onnx";
  return o;
}

class RunningServer {
 public:
  explicit RunningServer(std::unique_ptr<oracle::Server> s) : server_(std::move(s)) {
    thread_ = std::thread([this] { (void)server_->Run(); });
  }
  ~RunningServer() {
    server_->Stop();
    thread_.join();
  }
  int port() const { return server_->port(); }
  std::string url() const { return "https://127.0.0.1:" + std::to_string(port()); }
  oracle::Server& server() { return *server_; }

 private:
  std::unique_ptr<oracle::Server> server_;
  std::thread thread_;
};

}  // namespace framescope::testing
