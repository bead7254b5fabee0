// The oracle's HTTP front is libmicrohttpd (docs/oracle-protocol.md,
// "Limits and hostile clients", says why and is the contract): this file
// maps its callbacks onto the OIP routes, checks who calls before any body
// is read, and hands inferences to the workers while the connection waits
// suspended. Deadlines live in connection_deadlines.cpp, the wire format in
// oip.cpp.
#include "framescope/oracle/server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <gnutls/gnutls.h>
#include <microhttpd.h>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "connection_deadlines.h"
#include "framescope/base/prometheus.h"
#include "framescope/base/read_file.h"
#include "framescope/base/unique_fd.h"
#include "framescope/base/version.h"

namespace framescope::oracle {
namespace {

using Clock = std::chrono::steady_clock;
using Phase = ConnectionDeadlines::Phase;

// One infer request waiting for, or being run by, a worker. Lives in its
// Request; the connection stays suspended (so the Request stays alive)
// until the worker, or a shutdown, has set done and resumed it.
struct Job {
  MHD_Connection* connection = nullptr;
  const InferRequest* request = nullptr;
  InferResponse* response = nullptr;
  std::mutex mu;           // guards done and cancelled; held across push and suspend
  bool done = false;       // the response is complete
  bool cancelled = false;  // the server stopped before a worker took it
};

// Requests waiting for a detector: at most `depth`, else the caller answers 503.
class InferenceQueue {
 public:
  explicit InferenceQueue(std::size_t depth) : depth_(depth) {}
  bool TryPush(Job* job) {
    std::lock_guard lock(mu_);
    if (stop_ || jobs_.size() >= depth_) return false;
    jobs_.push_back(job);
    cv_.notify_one();
    return true;
  }
  // Worker side: the next job, or nullptr when stopping.
  Job* Pop() {
    std::unique_lock lock(mu_);
    cv_.wait(lock, [&] { return !jobs_.empty() || stop_; });
    if (stop_) return nullptr;
    Job* j = jobs_.front();
    jobs_.pop_front();
    return j;
  }
  // Refuses further pushes and hands back the jobs no worker took.
  std::deque<Job*> Stop() {
    std::lock_guard lock(mu_);
    stop_ = true;
    cv_.notify_all();
    return std::exchange(jobs_, {});
  }

 private:
  const std::size_t depth_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job*> jobs_;  // at most depth_
  bool stop_ = false;
};

// What a request's log line and metrics say.
struct RequestInfo {
  Clock::time_point start = Clock::now();
  bool infer = false;
  std::size_t images = 0, detections = 0;
  std::size_t received_bytes = 0, sent_bytes = 0;
  int status = 0;       // 0: no answer was queued (the connection ended first)
  std::string vehicle;  // the token's client, or the vehicle the request names; "": unknown
  std::string camera;
};

using Headers = std::vector<std::pair<std::string, std::string>>;

// A refusal decided at the headers but answered once the (small) body has
// been read and discarded: closing with unread bytes would reset the
// connection, and the client would see the reset instead of the answer.
struct Refusal {
  int status = 0;
  std::string message;
  Headers headers;
};

// One HTTP request, from its headers to its completion (MHD's *req_cls).
struct Request {
  std::string method, path;
  RequestInfo info;
  std::string body;                    // infer only, at most max_body_bytes
  std::size_t reserved_bytes = 0;      // of max_buffered_bytes, released at completion
  std::optional<InferRequest> parsed;  // views into body
  InferResponse response;
  Job job;
  bool submitted = false;  // the job went to the queue
  bool may_drain = false;  // a refusal may wait for the body (see Refusal)
  std::optional<Refusal> refusal;
  std::size_t drained_bytes = 0;
};

// One vehicle's (or other client's) share of /metrics.
struct ClientStats {
  std::map<int, std::uint64_t> requests;  // by HTTP status
  std::uint64_t images = 0, received_bytes = 0, sent_bytes = 0;
  prometheus::LatencyHistogram infer;
};

std::string PeerAddress(MHD_Connection* c) {
  const MHD_ConnectionInfo* ci = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
  if (!ci || !ci->client_addr) return "-";
  char buf[INET6_ADDRSTRLEN] = "-";
  const sockaddr* sa = ci->client_addr;
  if (sa->sa_family == AF_INET)
    ::inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(sa)->sin_addr, buf, sizeof buf);
  else if (sa->sa_family == AF_INET6)
    ::inet_ntop(AF_INET6, &reinterpret_cast<const sockaddr_in6*>(sa)->sin6_addr, buf, sizeof buf);
  return buf;
}

std::optional<std::string> Header(MHD_Connection* c, std::string_view name) {
  const char* v = MHD_lookup_connection_value(c, MHD_HEADER_KIND, std::string(name).c_str());
  if (!v) return std::nullopt;
  return std::string(v);
}

// How many header lines the request has, and how many of them are
// Content-Length and Transfer-Encoding.
struct HeaderCounts {
  int lines = 0, content_length = 0, transfer_encoding = 0;
};
MHD_Result CountHeader(void* cls, MHD_ValueKind, const char* key, const char*) {
  auto* n = static_cast<HeaderCounts*>(cls);
  ++n->lines;
  if (::strcasecmp(key, "Content-Length") == 0) ++n->content_length;
  if (::strcasecmp(key, "Transfer-Encoding") == 0) ++n->transfer_encoding;
  return MHD_YES;
}

// The client certificate check of mTLS, run by GnuTLS in the handshake
// (set per session when the connection starts): no certificate, or one the
// --client-ca did not sign, ends the handshake before any HTTP.
int VerifyClientCertificate(gnutls_session_t session) {
  unsigned status = 0;
  if (gnutls_certificate_verify_peers2(session, &status) != 0 || status != 0) return -1;
  return 0;
}

// The request's single answer. Errors are OIP error bodies naming the cause.
MHD_Result Answer(MHD_Connection* c, Request& r, int status, std::string_view body,
                  const char* content_type, const Headers& headers = {}) {
  MHD_Response* resp = MHD_create_response_from_buffer(body.size(), const_cast<char*>(body.data()),
                                                       MHD_RESPMEM_MUST_COPY);
  if (!resp) return MHD_NO;
  if (content_type) MHD_add_response_header(resp, "Content-Type", content_type);
  for (const auto& [name, value] : headers)
    MHD_add_response_header(resp, name.c_str(), value.c_str());
  r.info.status = status;
  r.info.sent_bytes = body.size();
  const MHD_Result ok = MHD_queue_response(c, static_cast<unsigned>(status), resp);
  MHD_destroy_response(resp);
  return ok;
}

MHD_Result Error(MHD_Connection* c, Request& r, int status, std::string_view message,
                 const Headers& headers = {}) {
  return Answer(c, r, status, EncodeError(message), "application/json", headers);
}

enum class Route { kLive, kReady, kServer, kMetrics, kModel, kModelReady, kInfer, kNone };

// The route of a path, and the model name it carries (for the model routes).
Route RouteOf(std::string_view path, std::string& model) {
  if (path == "/v2/health/live") return Route::kLive;
  if (path == "/v2/health/ready") return Route::kReady;
  if (path == "/v2") return Route::kServer;
  if (path == "/metrics") return Route::kMetrics;
  constexpr std::string_view kModels = "/v2/models/";
  if (path.substr(0, kModels.size()) != kModels) return Route::kNone;
  std::string_view rest = path.substr(kModels.size());
  const std::size_t slash = rest.find('/');
  model = std::string(rest.substr(0, slash));
  if (model.empty()) return Route::kNone;
  if (slash == std::string_view::npos) return Route::kModel;
  const std::string_view tail = rest.substr(slash);
  if (tail == "/ready") return Route::kModelReady;
  if (tail == "/infer") return Route::kInfer;
  return Route::kNone;
}

}  // namespace

class Server::Impl {
 public:
  explicit Impl(const ServerOptions& o)
      : options(o),
        deadlines(std::chrono::seconds(o.header_timeout_s), std::chrono::seconds(o.body_timeout_s)),
        queue(o.queue_depth) {}

  // --- called by the workers ---

  void Worker(Detector& detector) {
    while (Job* job = queue.Pop()) {
      const InferRequest& req = *job->request;
      InferResponse& resp = *job->response;
      resp.errors.assign(req.images.size(), "");
      for (std::size_t i = 0; i < req.images.size(); ++i) {
        auto dets = detector.DetectEncoded(req.images[i]);
        if (!dets.ok()) {
          resp.errors[i] = dets.status().message();
          continue;
        }
        for (Detection d : *dets) {
          d.image = static_cast<std::int32_t>(i);
          resp.detections.push_back(d);
        }
      }
      Finish(job, /*cancelled=*/false);
    }
  }

  // Marks a job done and wakes its connection. After the resume the event
  // loop may complete and free the Request (and the job in it) at once, so
  // the job's lock is released first and the job not touched after.
  static void Finish(Job* job, bool cancelled) {
    MHD_Connection* c = job->connection;
    {
      std::lock_guard lock(job->mu);
      job->done = true;
      job->cancelled = cancelled;
    }
    MHD_resume_connection(c);
  }

  // --- called by the event loops (libmicrohttpd's threads) ---

  std::shared_ptr<const TokenTable> Tokens() {
    std::lock_guard lock(tokens_mu);
    return tokens;
  }

  // Checks the bearer token; on success `info.vehicle` is its client's name
  // ("" for the shared token); on failure `why` says what was wrong.
  bool Authorized(MHD_Connection* c, Request& r, std::string& why) {
    const std::shared_ptr<const TokenTable> table = Tokens();
    if (!table) return true;  // allow_no_token
    const std::string h = Header(c, "Authorization").value_or("");
    constexpr std::string_view kBearer = "Bearer ";
    if (h.size() > kBearer.size() && std::string_view(h).substr(0, kBearer.size()) == kBearer) {
      if (auto who = table->Find(std::string_view(h).substr(kBearer.size()))) {
        r.info.vehicle = std::move(*who);
        return true;
      }
    }
    why = h.empty() ? "missing bearer token" : "bearer token refused";
    return false;
  }

  // A refusal at the headers: answered now, or, for a small body a client
  // is already sending, once that body is read and dropped (Refusal).
  MHD_Result Refuse(MHD_Connection* c, Request& r, int status, std::string message,
                    Headers headers = {}) {
    if (!r.may_drain) return Error(c, r, status, message, headers);
    r.info.status = status;  // what the log says if the client goes away first
    r.refusal = Refusal{status, std::move(message), std::move(headers)};
    return MHD_YES;
  }

  // The first call of a request: its headers are in, no body byte is read.
  // Everything that can be refused is refused here.
  MHD_Result OnHeaders(MHD_Connection* c, Request& r) {
    deadlines.Enter(c, Phase::kReceivingBody);
    HeaderCounts n;
    MHD_get_connection_values(c, MHD_HEADER_KIND, CountHeader, &n);
    // Framing first: where the body ends must be unambiguous, else nothing
    // after this request could be read safely, so these close at once.
    if (n.content_length > 1) return Error(c, r, 400, "more than one Content-Length header");
    if (n.content_length && n.transfer_encoding)
      return Error(c, r, 400, "both Content-Length and Transfer-Encoding");
    std::size_t declared = 0;
    if (auto cl = Header(c, "Content-Length")) {
      char* end = nullptr;
      errno = 0;
      const unsigned long long v = std::strtoull(cl->c_str(), &end, 10);
      if (errno || end == cl->c_str() || *end) return Error(c, r, 400, "malformed Content-Length");
      declared = v > SIZE_MAX ? SIZE_MAX : static_cast<std::size_t>(v);
    }
    const bool expects_continue = Header(c, "Expect").has_value();
    r.may_drain = !expects_continue &&
                  (n.transfer_encoding || (declared > 0 && declared <= kExpectContinueBytes));
    if (n.lines > options.max_headers)
      return Refuse(c, r, 431,
                    "too many header lines (" + std::to_string(n.lines) + "; at most " +
                        std::to_string(options.max_headers) + ")");
    std::string model;
    const Route route = RouteOf(r.path, model);
    if (route == Route::kNone) return Refuse(c, r, 404, "no such endpoint");
    const bool post = route == Route::kInfer;
    if (r.method != (post ? "POST" : "GET") && !(r.method == "HEAD" && !post))
      return Refuse(c, r, 405, "use " + std::string(post ? "POST" : "GET") + " here",
                    {{"Allow", post ? "POST" : "GET, HEAD"}});
    if (route == Route::kLive || route == Route::kReady) return Answer(c, r, 200, "", nullptr);
    if (std::string why; !Authorized(c, r, why))
      return Refuse(c, r, 401, why, {{"WWW-Authenticate", "Bearer"}});
    if (!model.empty() && model != options.model_name)
      return Refuse(c, r, 404,
                    "unknown model '" + model + "' (this server has '" + options.model_name + "')");
    switch (route) {
      case Route::kServer:
        return Answer(c, r, 200,
                      std::string(R"({"name":"framescope-oracle","version":")") + Version() +
                          R"(","extensions":["binary_tensor_data"]})",
                      "application/json");
      case Route::kMetrics:
        return Answer(c, r, 200, MetricsText(), "text/plain; version=0.0.4; charset=utf-8");
      case Route::kModel:
        return Answer(
            c, r, 200,
            R"({"name":")" + options.model_name + R"(","versions":[")" + version +
                R"("],"platform":"framescope-oracle","inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[-1]}],)"
                R"("outputs":[{"name":"DETECTIONS","datatype":"FP32","shape":[-1,7]},)"
                R"({"name":"ERRORS","datatype":"BYTES","shape":[-1]}]})",
            "application/json");
      case Route::kModelReady:
        return Answer(c, r, 200, "", nullptr);
      default:
        break;
    }
    // An infer request: its declared size is checked, and its share of the
    // body budget reserved, before the body is read.
    r.info.infer = true;
    if (declared > options.max_body_bytes)
      return Refuse(c, r, 413,
                    "request body of " + std::to_string(declared) + " bytes (at most " +
                        std::to_string(options.max_body_bytes) + ")");
    if (!Reserve(r, declared))
      return Refuse(c, r, 503,
                    "the oracle is receiving " + std::to_string(options.max_buffered_bytes) +
                        " bytes of other requests' bodies; retry",
                    {{"Retry-After", std::to_string(options.retry_after_s)}});
    r.body.reserve(declared);
    return MHD_YES;
  }

  // Takes `bytes` more of max_buffered_bytes for this request's body.
  bool Reserve(Request& r, std::size_t bytes) {
    std::lock_guard lock(buffered_mu);
    if (buffered_bytes + bytes > options.max_buffered_bytes) return false;
    buffered_bytes += bytes;
    r.reserved_bytes += bytes;
    return true;
  }
  void Release(Request& r) {
    std::lock_guard lock(buffered_mu);
    buffered_bytes -= r.reserved_bytes;
    r.reserved_bytes = 0;
  }
  // A piece of an infer body.
  MHD_Result OnBody(Request& r, const char* data, std::size_t size) {
    if (r.body.size() + size > options.max_body_bytes) {
      // Only a chunked body gets here (a declared one was checked): the
      // connection is closed without an answer, and the line says why.
      r.info.status = 413;
      return MHD_NO;
    }
    if (r.body.size() + size > r.reserved_bytes &&
        !Reserve(r, r.body.size() + size - r.reserved_bytes)) {
      r.info.status = 503;
      return MHD_NO;
    }
    r.body.append(data, size);
    r.info.received_bytes = r.body.size();
    return MHD_YES;
  }

  // The body is in: parse, queue for a worker and suspend; or, resumed,
  // answer with what the worker found.
  MHD_Result OnComplete(MHD_Connection* c, Request& r) {
    if (r.submitted) {
      // Resumed by Finish: done is set, and no other thread touches the job.
      if (r.job.cancelled) return Error(c, r, 503, "the oracle is shutting down");
      r.info.images = r.parsed->images.size();
      r.info.detections = r.response.detections.size();
      Encoded e = EncodeInferResponse(r.response, r.parsed->binary_output);
      if (e.header_length)
        return Answer(c, r, 200, e.body, "application/octet-stream",
                      {{std::string(kHeaderLengthField), std::to_string(*e.header_length)}});
      return Answer(c, r, 200, e.body, "application/json");
    }
    deadlines.Enter(c, Phase::kAnswering);
    const std::optional<std::string> hl = Header(c, kHeaderLengthField);
    std::optional<std::string_view> header_length;
    if (hl) header_length = *hl;
    auto parsed = ParseInferRequest(r.body, header_length, options.limits);
    if (!parsed.ok())
      return Error(c, r, parsed.status().code() == Code::kTooLarge ? 413 : 400,
                   parsed.status().message());
    const std::string& named = parsed->from.vehicle_id;
    if (!named.empty() && !r.info.vehicle.empty() && named != r.info.vehicle)
      return Error(c, r, 403,
                   "the bearer token is '" + r.info.vehicle + "''s, the request names vehicle '" +
                       named + "'");
    if (r.info.vehicle.empty()) r.info.vehicle = named;
    r.info.camera = parsed->from.camera;
    r.parsed = std::move(parsed).value();
    r.response.model_name = options.model_name;
    r.response.model_version = version;
    r.response.id = r.parsed->id;
    r.job.connection = c;
    r.job.request = &*r.parsed;
    r.job.response = &r.response;
    // Held across push and suspend, so that a quick worker's resume comes
    // after the suspend it undoes.
    std::lock_guard lock(r.job.mu);
    if (!queue.TryPush(&r.job))
      return Error(c, r, 503,
                   "inference queue full (" + std::to_string(options.queue_depth) + " waiting)",
                   {{"Retry-After", std::to_string(options.retry_after_s)}});
    r.submitted = true;
    MHD_suspend_connection(c);
    return MHD_YES;
  }

  MHD_Result OnRequest(MHD_Connection* c, const char* url, const char* method,
                       const char* upload_data, std::size_t* upload_data_size, void** req_cls) {
    auto* r = static_cast<Request*>(*req_cls);
    if (!r) {
      r = new Request;  // freed by OnCompleted, whatever happens next
      r->method = method;
      r->path = std::string(url).substr(0, 256);
      *req_cls = r;
      if (client_ca) {
        // Defence in depth: the handshake already required a good certificate.
        const MHD_ConnectionInfo* ci =
            MHD_get_connection_info(c, MHD_CONNECTION_INFO_GNUTLS_SESSION);
        if (!ci || !ci->tls_session ||
            VerifyClientCertificate(static_cast<gnutls_session_t>(ci->tls_session)) != 0)
          return Error(c, *r, 403, "no client certificate signed by --client-ca");
      }
      return OnHeaders(c, *r);
    }
    if (*upload_data_size > 0) {
      const std::size_t n = *upload_data_size;
      *upload_data_size = 0;
      if (r->refusal) {
        // Read and dropped; a chunked body past the drain limit is cut.
        r->drained_bytes += n;
        return r->drained_bytes <= kExpectContinueBytes ? MHD_YES : MHD_NO;
      }
      if (!r->info.infer) return MHD_YES;  // a body on a GET: ignored
      return OnBody(*r, upload_data, n);
    }
    if (r->refusal)
      return Error(c, *r, r->refusal->status, r->refusal->message, r->refusal->headers);
    if (!r->info.infer) return MHD_YES;
    return OnComplete(c, *r);
  }

  void OnCompleted(MHD_Connection* c, void** req_cls) {
    auto* r = static_cast<Request*>(*req_cls);
    *req_cls = nullptr;
    deadlines.Enter(c, Phase::kAwaitingHeaders);
    if (!r) return;
    Release(*r);
    Log(PeerAddress(c), *r);
    delete r;
  }

  void OnConnection(MHD_Connection* c, MHD_ConnectionNotificationCode code) {
    if (code == MHD_CONNECTION_NOTIFY_CLOSED) {
      deadlines.Closed(c);
      return;
    }
    const MHD_ConnectionInfo* fd = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
    if (fd) deadlines.Opened(c, fd->connect_fd);
    if (!client_ca) return;
    const MHD_ConnectionInfo* ci = MHD_get_connection_info(c, MHD_CONNECTION_INFO_GNUTLS_SESSION);
    if (!ci || !ci->tls_session) return;
    auto session = static_cast<gnutls_session_t>(ci->tls_session);
    gnutls_certificate_server_set_request(session, GNUTLS_CERT_REQUIRE);
    gnutls_session_set_verify_function(session, VerifyClientCertificate);
  }

  // libmicrohttpd's own messages (refused connections, TLS and protocol
  // errors): kept for Create's errors, and logged at most kLogBurst per
  // kLogWindow, so a client cannot flood the journal through them.
  void OnLibraryMessage(const char* format, va_list args) {
    char text[512];
    std::vsnprintf(text, sizeof text, format, args);
    std::string line = text;
    while (!line.empty() && (line.back() == '\n' || line.back() == ' ')) line.pop_back();
    std::lock_guard lock(library_log_mu);
    last_library_message = line;
    if (!options.log || !serving) return;
    const Clock::time_point now = Clock::now();
    if (now - library_window_start > kLogWindow) {
      if (library_suppressed)
        options.log("http: " + std::to_string(library_suppressed) + " more such messages");
      library_window_start = now;
      library_logged = 0;
      library_suppressed = 0;
    }
    if (library_logged++ < kLogBurst)
      options.log("http: " + line);
    else
      ++library_suppressed;
  }

  // The client's stats, created on first use; past kMaxMetricVehicles the
  // rest share "_other", so a shared token's callers cannot grow the map
  // without bound. Called with stats_mu held.
  ClientStats& StatsFor(const std::string& vehicle) {
    const std::string& label = vehicle.empty() ? kUnknownVehicle : vehicle;
    auto it = stats.find(label);
    if (it != stats.end()) return *it->second;
    if (stats.size() >= Server::kMaxMetricVehicles) {
      auto& other = stats[kOtherVehicles];
      if (!other) other = std::make_unique<ClientStats>();
      return *other;
    }
    return *(stats[label] = std::make_unique<ClientStats>());
  }

  void Log(const std::string& peer, const Request& r) {
    const RequestInfo& info = r.info;
    const double latency_ms =
        std::chrono::duration<double, std::milli>(Clock::now() - info.start).count();
    if (info.status) {
      std::lock_guard lock(stats_mu);
      ClientStats& s = StatsFor(info.vehicle);
      ++s.requests[info.status];
      s.images += info.images;
      s.received_bytes += info.received_bytes;
      s.sent_bytes += info.sent_bytes;
      if (info.infer) s.infer.Observe(static_cast<std::uint64_t>(latency_ms * 1e6));
    }
    if (!options.log) return;
    char line[640];
    std::snprintf(line, sizeof line,
                  "%s %s %s images=%zu detections=%zu bytes_in=%zu bytes_out=%zu latency_ms=%.1f "
                  "from=%s vehicle=%s camera=%s",
                  r.method.substr(0, 16).c_str(), r.path.substr(0, 128).c_str(),
                  info.status ? std::to_string(info.status).c_str() : "closed", info.images,
                  info.detections, info.received_bytes, info.sent_bytes, latency_ms, peer.c_str(),
                  info.vehicle.empty() ? "-" : info.vehicle.c_str(),
                  info.camera.empty() ? "-" : info.camera.c_str());
    options.log(line);
  }

  std::string MetricsText() {
    using prometheus::AppendHeader;
    using prometheus::LabelValue;
    std::string out;
    std::lock_guard lock(stats_mu);
    AppendHeader(out, "framescope_oracle_requests_total", "counter",
                 "HTTP requests answered, by vehicle (or other client) and status code.");
    for (const auto& [vehicle, s] : stats)
      for (const auto& [code, n] : s->requests)
        out += "framescope_oracle_requests_total{vehicle=\"" + LabelValue(vehicle) + "\",code=\"" +
               std::to_string(code) + "\"} " + std::to_string(n) + "\n";
    const std::pair<const char*, const char*> sums[] = {
        {"framescope_oracle_images_total", "Images received in infer requests."},
        {"framescope_oracle_received_bytes_total", "Request body bytes received."},
        {"framescope_oracle_sent_bytes_total", "Response body bytes sent."}};
    for (int k = 0; k < 3; ++k) {
      AppendHeader(out, sums[k].first, "counter", sums[k].second);
      for (const auto& [vehicle, s] : stats) {
        const std::uint64_t v = k == 0 ? s->images : k == 1 ? s->received_bytes : s->sent_bytes;
        out += std::string(sums[k].first) + "{vehicle=\"" + LabelValue(vehicle) + "\"} " +
               std::to_string(v) + "\n";
      }
    }
    AppendHeader(out, "framescope_oracle_infer_duration_seconds", "histogram",
                 "From an infer request's headers to its answer, by vehicle.");
    for (const auto& [vehicle, s] : stats)
      prometheus::AppendHistogram(out, "framescope_oracle_infer_duration_seconds",
                                  "vehicle=\"" + LabelValue(vehicle) + "\"", s->infer);
    AppendHeader(out, "framescope_oracle_connections", "gauge", "Open client connections.");
    out += "framescope_oracle_connections " + std::to_string(deadlines.open()) + "\n";
    AppendHeader(out, "framescope_oracle_connections_cut_total", "counter",
                 "Connections cut for missing a deadline, by what was late.");
    out += "framescope_oracle_connections_cut_total{phase=\"headers\"} " +
           std::to_string(deadlines.cut_awaiting_headers()) + "\n";
    out += "framescope_oracle_connections_cut_total{phase=\"body\"} " +
           std::to_string(deadlines.cut_receiving_body()) + "\n";
    AppendHeader(out, "framescope_oracle_buffered_bytes", "gauge",
                 "Request body bytes reserved by requests being received or labelled.");
    {
      std::lock_guard b(buffered_mu);
      out += "framescope_oracle_buffered_bytes " + std::to_string(buffered_bytes) + "\n";
    }
    AppendHeader(out, "framescope_oracle_clients", "gauge",
                 "Clients with a bearer token of their own (0: one shared token, or none).");
    const auto table = Tokens();
    out += "framescope_oracle_clients " +
           std::to_string(table && !table->shared() ? table->size() : 0) + "\n";
    AppendHeader(out, "framescope_oracle_build_info", "gauge",
                 "framescope-oracle's version and its model's, as labels; always 1.");
    out += "framescope_oracle_build_info{version=\"" + LabelValue(Version()) +
           "\",model_version=\"" + LabelValue(version) + "\"} 1\n";
    AppendHeader(out, "process_start_time_seconds", "gauge",
                 "Start time of the process since the Unix epoch, in seconds.");
    out += "process_start_time_seconds " + prometheus::Number(start_time_seconds) + "\n";
    return out;
  }

  // Stops serving: no new inference; queued jobs answered 503; running
  // ones finished; then the event loops stopped. Idempotent.
  void Shutdown() {
    std::lock_guard lock(shutdown_mu);
    if (shut_down) return;
    shut_down = true;
    for (Job* job : queue.Stop()) Finish(job, /*cancelled=*/true);
    for (auto& w : workers) w.join();
    if (daemon) MHD_stop_daemon(daemon);  // closes the listening socket too
    daemon = nullptr;
  }

  // The C callbacks: each hands its call to the Impl in `cls`.
  static MHD_Result OnRequestCallback(void* cls, MHD_Connection* c, const char* url,
                                      const char* method, const char*, const char* upload_data,
                                      std::size_t* upload_data_size, void** req_cls) {
    return static_cast<Impl*>(cls)->OnRequest(c, url, method, upload_data, upload_data_size,
                                              req_cls);
  }
  static void OnCompletedCallback(void* cls, MHD_Connection* c, void** req_cls,
                                  MHD_RequestTerminationCode) {
    static_cast<Impl*>(cls)->OnCompleted(c, req_cls);
  }
  static void OnConnectionCallback(void* cls, MHD_Connection* c, void**,
                                   MHD_ConnectionNotificationCode code) {
    static_cast<Impl*>(cls)->OnConnection(c, code);
  }
  static void OnLibraryMessageCallback(void* cls, const char* format, va_list args) {
    static_cast<Impl*>(cls)->OnLibraryMessage(format, args);
  }

  static constexpr const char* kUnknownVehicle = "-";      // unauthenticated, or never named
  static constexpr const char* kOtherVehicles = "_other";  // no identity starts with '_'
  static constexpr int kLogBurst = 10;
  static constexpr auto kLogWindow = std::chrono::seconds(10);

  // Set by Create, then read-only.
  ServerOptions options;
  std::string version;
  double start_time_seconds = 0;
  bool client_ca = false;
  std::string cert_pem, key_pem, ca_pem;  // must outlive the daemon
  int port = 0;

  // Any thread.
  ConnectionDeadlines deadlines;
  InferenceQueue queue;
  // Null only with allow_no_token. Replaced whole by ReloadTokens; a request
  // keeps the table it started with (shared_ptr copy under the lock).
  std::mutex tokens_mu;
  std::shared_ptr<const TokenTable> tokens;
  std::mutex stats_mu;
  std::map<std::string, std::unique_ptr<ClientStats>> stats;  // at most kMaxMetricVehicles + 1
  std::mutex buffered_mu;
  std::size_t buffered_bytes = 0;  // at most options.max_buffered_bytes
  std::mutex library_log_mu;
  std::string last_library_message;
  bool serving = false;  // false while Create runs: start-up errors are returned, not logged
  Clock::time_point library_window_start;
  int library_logged = 0, library_suppressed = 0;

  // Workers: created by Create, joined by Shutdown.
  std::vector<std::unique_ptr<Detector>> detectors;
  std::vector<std::thread> workers;

  // Run and Stop.
  std::mutex run_mu;
  std::condition_variable run_cv;
  bool stop_requested = false;

  std::mutex shutdown_mu;
  bool shut_down = false;
  MHD_Daemon* daemon = nullptr;
};

namespace {

// The listening socket, bound and listening; MHD owns it once started.
Result<UniqueFd> Listen(const std::string& host, int port, int& bound_port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string where = host + ":" + std::to_string(port);
  if (int rc = ::getaddrinfo(host.empty() ? nullptr : host.c_str(), std::to_string(port).c_str(),
                             &hints, &found);
      rc != 0)
    return InvalidArgument("cannot bind " + where + ": " + ::gai_strerror(rc));
  std::unique_ptr<addrinfo, decltype(&::freeaddrinfo)> list(found, ::freeaddrinfo);
  UniqueFd fd(::socket(found->ai_family, found->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!fd.valid()) return ErrnoStatus("cannot bind " + where + ": socket", errno);
  const int one = 1;
  ::setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd.get(), found->ai_addr, found->ai_addrlen) != 0)
    return ErrnoStatus("cannot bind " + where, errno);
  if (::listen(fd.get(), 128) != 0) return ErrnoStatus("cannot listen on " + where, errno);
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  if (::getsockname(fd.get(), reinterpret_cast<sockaddr*>(&addr), &len) != 0)
    return ErrnoStatus("cannot read the port bound on " + where, errno);
  bound_port = ntohs(addr.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&addr)->sin6_port
                                                : reinterpret_cast<sockaddr_in*>(&addr)->sin_port);
  return fd;
}

}  // namespace

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Server::~Server() {
  Stop();
  impl_->Shutdown();
}

Result<std::unique_ptr<Server>> Server::Create(const ServerOptions& o) {
  if (o.token.empty() && o.tokens_file.empty() && !o.allow_no_token)
    return InvalidArgument("no bearer token configured (refusing to serve without one)");
  if (!o.token.empty() && !o.tokens_file.empty())
    return InvalidArgument("a shared token and a tokens file: choose one");
  if (o.workers < 1 || o.queue_depth < 1 || o.http_threads < 1)
    return InvalidArgument("workers, queue depth and HTTP threads must be >= 1");
  if (o.max_connections < 1 || o.max_connections_per_address < 1 || o.header_timeout_s < 1 ||
      o.body_timeout_s < 1 || o.idle_timeout_s < 1 || o.max_headers < 1)
    return InvalidArgument("connection limits and timeouts must be >= 1");
  if (o.max_buffered_bytes < o.max_body_bytes)
    return InvalidArgument("--max-buffered-bytes (" + std::to_string(o.max_buffered_bytes) +
                           ") must be at least --max-body-bytes (" +
                           std::to_string(o.max_body_bytes) + ")");
  auto impl = std::make_unique<Impl>(o);
  Impl* m = impl.get();
  m->start_time_seconds =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  if (!o.tokens_file.empty()) {
    FS_ASSIGN_OR_RETURN(auto table, TokenTable::Load(o.tokens_file));
    m->tokens = std::make_shared<const TokenTable>(std::move(table));
  } else if (!o.token.empty()) {
    m->tokens = std::make_shared<const TokenTable>(TokenTable::Shared(o.token));
  }
  for (auto [file, pem] : {std::pair{&o.cert_file, &m->cert_pem},
                           {&o.key_file, &m->key_pem},
                           {&o.client_ca_file, &m->ca_pem}}) {
    if (file->empty()) continue;
    auto text = ReadFile(*file);
    if (!text.ok()) return text.status().WithContext("TLS");
    if (text->empty()) return InvalidArgument("TLS: '" + *file + "' is empty");
    *pem = std::move(*text);
  }
  m->client_ca = !o.client_ca_file.empty();
  DetectorOptions detector = o.detector;
  for (int i = 0; i < o.workers; ++i) {
    auto d = Detector::Load(detector);
    if (!d.ok()) return d.status();
    detector.version = (*d)->version();  // the rest need not hash the file again
    m->detectors.push_back(std::move(d).value());
  }
  m->version = m->detectors[0]->version();
  FS_ASSIGN_OR_RETURN(auto listener, Listen(o.host, o.port, m->port));

  std::vector<MHD_OptionItem> opts = {
      {MHD_OPTION_LISTEN_SOCKET, listener.get(), nullptr},
      {MHD_OPTION_EXTERNAL_LOGGER, reinterpret_cast<intptr_t>(&Impl::OnLibraryMessageCallback), m},
      {MHD_OPTION_NOTIFY_COMPLETED, reinterpret_cast<intptr_t>(&Impl::OnCompletedCallback), m},
      {MHD_OPTION_NOTIFY_CONNECTION, reinterpret_cast<intptr_t>(&Impl::OnConnectionCallback), m},
      {MHD_OPTION_CONNECTION_LIMIT, o.max_connections, nullptr},
      {MHD_OPTION_PER_IP_CONNECTION_LIMIT, o.max_connections_per_address, nullptr},
      {MHD_OPTION_CONNECTION_TIMEOUT, o.idle_timeout_s, nullptr},
      {MHD_OPTION_CONNECTION_MEMORY_LIMIT, static_cast<intptr_t>(o.max_header_bytes), nullptr},
      {MHD_OPTION_HTTPS_MEM_CERT, 0, m->cert_pem.data()},
      {MHD_OPTION_HTTPS_MEM_KEY, 0, m->key_pem.data()},
      {MHD_OPTION_HTTPS_PRIORITIES, 0,
       const_cast<char*>("NORMAL:-VERS-ALL:+VERS-TLS1.3:+VERS-TLS1.2")},
  };
  if (o.http_threads > 1) opts.push_back({MHD_OPTION_THREAD_POOL_SIZE, o.http_threads, nullptr});
  if (m->client_ca) opts.push_back({MHD_OPTION_HTTPS_MEM_TRUST, 0, m->ca_pem.data()});
  opts.push_back({MHD_OPTION_END, 0, nullptr});
  const unsigned flags = MHD_USE_TLS | MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL |
                         MHD_ALLOW_SUSPEND_RESUME | MHD_USE_ERROR_LOG;
  m->daemon = MHD_start_daemon(flags, 0, nullptr, nullptr, &Impl::OnRequestCallback, m,
                               MHD_OPTION_ARRAY, opts.data(), MHD_OPTION_END);
  if (!m->daemon) {
    std::lock_guard lock(m->library_log_mu);
    return InvalidArgument(
        "TLS: '" + o.cert_file + "' and '" + o.key_file + "' are not a usable certificate and key" +
        (o.client_ca_file.empty() ? "" : " (or '" + o.client_ca_file + "' is not a CA bundle)") +
        (m->last_library_message.empty() ? "" : ": " + m->last_library_message));
  }
  (void)listener.Release();  // the daemon closes it
  {
    std::lock_guard lock(m->library_log_mu);
    m->serving = true;
  }
  for (auto& d : m->detectors) m->workers.emplace_back([m, det = d.get()] { m->Worker(*det); });
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

int Server::port() const {
  return impl_->port;
}
const std::string& Server::model_version() const {
  return impl_->version;
}

Result<std::size_t> Server::ReloadTokens() {
  if (impl_->options.tokens_file.empty())
    return InvalidArgument("no tokens file to reload (the oracle was started without --tokens)");
  FS_ASSIGN_OR_RETURN(auto table, TokenTable::Load(impl_->options.tokens_file));
  auto fresh = std::make_shared<const TokenTable>(std::move(table));
  const std::size_t n = fresh->size();
  std::lock_guard lock(impl_->tokens_mu);
  impl_->tokens = std::move(fresh);
  return n;
}

Status Server::Run() {
  {
    std::unique_lock lock(impl_->run_mu);
    impl_->run_cv.wait(lock, [&] { return impl_->stop_requested; });
  }
  impl_->Shutdown();
  return Status::Ok();
}

void Server::Stop() {
  {
    std::lock_guard lock(impl_->run_mu);
    impl_->stop_requested = true;
  }
  impl_->run_cv.notify_all();
}

}  // namespace framescope::oracle
