// The vehicle's Open Inference Protocol client, over libcurl.
//
// One Client keeps one curl handle, so the TLS connection is reused across
// requests (HTTP/1.1 keep-alive, HTTP/2 when the server offers it through
// ALPN). TLS is verified by default: the server's certificate against
// ca_file (or the system store) and its host name; `insecure` switches both
// off (the caller warns). The bearer token goes into one request header and
// nowhere else: never into a log line or an error message.
//
// Every call returns what happened on the wire, success or not, with the
// bytes that went each way; `status` classifies the outcome for the caller:
//   ok                  200 and a well-formed OIP response
//   kUnavailable        try again later: no connection, timeout, 5xx, 408,
//                       429, a truncated or garbled response
//   kPermissionDenied   401/403 or a TLS verification failure: the frames
//                       are fine, the credentials or certificates are not
//   kTooLarge           413: the batch (or one image) is over the server's limit
//   kInvalidArgument    any other 4xx: the server refuses this request
// Thread-safety: one thread per Client. `cancel`, when set, is polled during
// a transfer; once it reads true the transfer aborts (kUnavailable).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include "framescope/base/status.h"
#include "framescope/oracle/oip.h"

namespace framescope::oracle {

struct ClientOptions {
  std::string url;  // base, e.g. https://oracle.example:8443
  std::string model = "framescope-oracle";
  std::string token;  // bearer token; empty: no Authorization header
  std::string ca_file;
  std::string client_cert_file;  // mTLS, with client_key_file
  std::string client_key_file;
  bool insecure = false;
  std::int64_t connect_timeout_ms = 5000;
  std::int64_t timeout_ms = 30000;
  std::size_t max_response_bytes = 16u << 20;
  const std::atomic<bool>* cancel = nullptr;
  // Who is calling (docs/oracle-protocol.md, "Who is calling"): sent in
  // every infer request's parameters, and its id is "VEHICLE-N" (N counts
  // this client's requests). The User-Agent header; empty: framescope/VERSION.
  RequestIdentity from;
  std::string user_agent;
};

struct Reply {
  Status status;
  int http_status = 0;  // 0: no HTTP response
  std::optional<std::int64_t> retry_after_s;
  std::int64_t bytes_up = 0, bytes_down = 0, latency_ms = 0;
  InferResponse response;  // when status is ok
};

class Client {
 public:
  static Result<std::unique_ptr<Client>> Create(const ClientOptions& options);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // POST /v2/models/{model}/infer with the binary tensor extension.
  Reply Infer(std::span<const std::span<const std::uint8_t>> images);
  // GET /v2/health/ready: ok when the server answers 200.
  Reply Ready();

 private:
  class Impl;
  explicit Client(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The bearer token: the contents of `token_file` if set, else of the systemd
// credential `oracle-token` ($CREDENTIALS_DIRECTORY/oracle-token) if present,
// else empty. Trailing whitespace is dropped; a credential that says "none"
// (the packaged unit's default) is no token. Errors name the file, never
// the contents.
Result<std::string> LoadToken(const std::string& token_file);

}  // namespace framescope::oracle
