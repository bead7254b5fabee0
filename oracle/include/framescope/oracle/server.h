// The reference labelling oracle: an HTTPS server of the Open Inference
// Protocol (docs/oracle-protocol.md) that labels JPEGs with the CenterNet
// detector. `framescope-oracle` (tools/oracle) is a thin main around it.
//
//   GET  /v2/health/live, /v2/health/ready   no token needed (probes)
//   GET  /v2                                  server metadata
//   GET  /v2/models/{model}                   model metadata
//   GET  /v2/models/{model}/ready
//   POST /v2/models/{model}/infer             labels a batch
//   GET  /metrics                             Prometheus text, per vehicle
//
// Who calls: one shared token, or a tokens file naming each client
// (tokens.h). A per-vehicle token names the vehicle; with the shared token
// the vehicle is the one the request names (parameters.vehicle_id), and a
// request whose named vehicle is not its token's is refused (403). The
// vehicle goes into each request's log line and the metrics' labels (at
// most kMaxMetricVehicles of them; later ones count as "_other").
//
// Limits, each answered with its HTTP status and an OIP error body naming it
// (docs/oracle-protocol.md, "Limits and hostile clients"): a Content-Length over max_body_bytes
// or a batch over max_images: 413; request line and headers over
// max_header_bytes, or more than max_headers header lines: 431; two
// Content-Length headers, or one with Transfer-Encoding: 400; every worker
// busy and queue_depth requests waiting: 503 with Retry-After; bodies being
// received by others already holding max_buffered_bytes: 503 with
// Retry-After; bad or missing token: 401, answered as soon as the headers
// are in, before any body byte is read. A JPEG that does not decode fails
// that image (ERRORS[i]), not the batch.
//
// Hostile clients (the same section): the front
// is libmicrohttpd's event loop, so a connection costs a socket and at most
// max_header_bytes of memory, never a thread. The TLS handshake and the
// headers must arrive within header_timeout_s of the connection (or of the
// previous answer on a kept-alive one), the body within body_timeout_s of
// its headers, and no connection may sit silent for idle_timeout_s; one
// past its deadline is cut. At most max_connections at once, at most
// max_connections_per_address from one client address; more are closed at
// accept.
//
// Threads: `http_threads` event loops serve every connection; `workers`
// threads each own a Detector and run the inferences, while the
// connection waits suspended (no thread held). One more thread cuts
// connections past their deadline.
// Thread-safety: Create and the destructor on one thread; Run blocks that
// thread until Stop, which any thread may call.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "framescope/base/status.h"
#include "framescope/oracle/detector.h"
#include "framescope/oracle/oip.h"
#include "framescope/oracle/tokens.h"

namespace framescope::oracle {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 8443;  // 0: any free port (see Server::port)
  std::string cert_file;
  std::string key_file;
  std::string client_ca_file;  // non-empty: mTLS, clients must present a certificate it signed
  std::string token;           // the shared bearer token; or tokens_file; or allow_no_token
  std::string tokens_file;     // per-client tokens (tokens.h), reread by ReloadTokens
  bool allow_no_token = false;
  std::string model_name = "framescope-oracle";
  int workers = 2;
  std::size_t queue_depth = 8;
  int http_threads = 2;  // event loops; each serves many connections
  std::size_t max_body_bytes = 64u << 20;
  std::size_t max_buffered_bytes = 128u << 20;  // request bodies held at once, all connections
  std::size_t max_header_bytes = 32u << 10;     // request line and headers of one request
  int max_headers = 64;                         // header lines of one request
  int max_connections = 512;
  int max_connections_per_address = 32;  // a fleet behind one NAT address shares it
  RequestLimits limits;
  int retry_after_s = 1;
  int header_timeout_s = 10;  // TLS handshake and headers, from connect or the last answer
  int body_timeout_s = 120;   // the whole body, from its headers
  int idle_timeout_s = 30;    // no byte either way for this long: cut
  DetectorOptions detector;
  // One line per request; called from the event-loop threads, must be thread-safe.
  std::function<void(std::string_view line)> log;
};

class Server {
 public:
  // Loads one detector per worker and binds the port; errors name the file
  // or the address at fault.
  static Result<std::unique_ptr<Server>> Create(const ServerOptions& options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  static constexpr std::size_t kMaxMetricVehicles = 1000;

  int port() const;
  const std::string& model_version() const;
  // Rereads tokens_file; on an error keeps the tokens it had. Returns how
  // many clients the file names. Any thread, while Run serves.
  Result<std::size_t> ReloadTokens();
  // Serves until Stop. Stop may come from another thread at any moment,
  // even before Run has begun listening (then Run returns at once).
  Status Run();
  void Stop();

 private:
  class Impl;
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace framescope::oracle
