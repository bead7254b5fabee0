// framescope-oracle-load: a bounded load generator for an OIP oracle over
// HTTPS, with our own client (so it measures what the vehicle sees).
//   framescope-oracle-load --url URL --ca-file FILE --token-file FILE --batch N
//       [--connections C] [--requests N] [--seconds S] [--video FILE]
// Every connection posts batches of N frames of the video until `requests`
// have been sent or `seconds` have passed, whichever comes first. Prints
// one line: requests, outcomes by HTTP status, requests and images per
// second, p50 / p99 / max latency.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <thread>
#include <vector>

#include "framescope/base/command_line.h"
#include "framescope/oracle/client.h"

namespace {

using Clock = std::chrono::steady_clock;

int Fail(const std::string& m) {
  std::fprintf(stderr, "framescope-oracle-load: %s\n", m.c_str());
  return 2;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

}  // namespace

int main(int argc, char** argv) {
  framescope::oracle::ClientOptions c;
  std::string token_file, video = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  long batch = 1, connections = 2, requests = 50;
  double seconds = 60;
  CLI::App app{"framescope-oracle-load: a bounded load generator for an OIP oracle over HTTPS",
               "framescope-oracle-load"};
  app.add_option("--url", c.url, "the oracle, https://HOST:PORT")->required();
  app.add_option("--ca-file", c.ca_file, "CA that signed the oracle's certificate");
  app.add_option("--token-file", token_file, "the bearer token");
  app.add_option("--model", c.model, "the model name")->capture_default_str();
  app.add_option("--video", video, "footage the batches are cut from")->capture_default_str();
  app.add_option("--batch", batch, "frames per request")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  app.add_option("--connections", connections, "connections posting at once")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--requests", requests, "requests in all, at most")
      ->check(CLI::Range(1L, 100000000L))
      ->capture_default_str();
  app.add_option("--seconds", seconds, "time limit")
      ->check(CLI::Range(1e-3, 86400.0))
      ->capture_default_str();
  if (auto exit = framescope::ParseCommandLine(app, argc, argv)) return *exit;
  auto token = framescope::oracle::LoadToken(token_file);
  if (!token.ok()) return Fail(token.status().message());
  c.token = *token;
  c.timeout_ms = static_cast<std::int64_t>(seconds * 1000) + 60000;

  // The batch: `batch` consecutive frames, JPEG-encoded once.
  std::vector<std::vector<std::uint8_t>> jpegs;
  cv::VideoCapture cap(video);
  cv::Mat f;
  while (static_cast<long>(jpegs.size()) < batch && cap.read(f)) {
    jpegs.emplace_back();
    cv::imencode(".jpg", f, jpegs.back(), {cv::IMWRITE_JPEG_QUALITY, 90});
  }
  if (static_cast<long>(jpegs.size()) < batch) return Fail("'" + video + "' has too few frames");
  const std::vector<std::span<const std::uint8_t>> images(jpegs.begin(), jpegs.end());

  std::atomic<long> issued{0};
  std::mutex mu;
  std::vector<double> latencies_ms;
  std::map<int, long> by_status;
  long bytes_up = 0;
  const auto t0 = Clock::now();
  const auto deadline = t0 + std::chrono::duration<double>(seconds);
  std::vector<std::thread> threads;
  for (long k = 0; k < connections; ++k)
    threads.emplace_back([&] {
      auto client = framescope::oracle::Client::Create(c);
      if (!client.ok()) {
        std::fprintf(stderr, "framescope-oracle-load: %s\n", client.status().message().c_str());
        return;
      }
      while (Clock::now() < deadline && issued.fetch_add(1) < requests) {
        framescope::oracle::Reply r = (*client)->Infer(images);
        std::lock_guard lock(mu);
        if (!r.status.ok() && by_status[r.http_status]++ == 0)
          std::fprintf(stderr, "framescope-oracle-load: first HTTP %d: %s\n", r.http_status,
                       r.status.message().c_str());
        if (r.status.ok()) ++by_status[r.http_status];
        bytes_up += r.bytes_up;
        if (r.status.ok()) latencies_ms.push_back(static_cast<double>(r.latency_ms));
      }
    });
  for (auto& t : threads) t.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  long total = 0;
  std::string statuses;
  for (const auto& [status, n] : by_status) {
    total += n;
    statuses += " http_" + std::to_string(status) + "=" + std::to_string(n);
  }
  const double ok = static_cast<double>(latencies_ms.size());
  std::printf(
      "batch=%ld connections=%ld requests=%ld%s seconds=%.1f rps=%.2f images_per_s=%.1f "
      "p50_ms=%.0f p99_ms=%.0f max_ms=%.0f\n",
      batch, connections, total, statuses.c_str(), elapsed, ok / elapsed,
      ok * static_cast<double>(batch) / elapsed, Percentile(latencies_ms, 0.5),
      Percentile(latencies_ms, 0.99), Percentile(latencies_ms, 1.0));
  return total == static_cast<long>(latencies_ms.size()) ? 0 : 1;
}
