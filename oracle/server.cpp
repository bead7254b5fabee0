#include "framescope/oracle/server.h"

#include <httplib.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "framescope/base/prometheus.h"
#include "framescope/base/version.h"

namespace framescope::oracle {
namespace {

using Clock = std::chrono::steady_clock;

// httplib's connection pool with a bounded backlog: when every thread is
// busy and `capacity` connections wait, enqueue blocks the accept loop, so
// further clients wait in the kernel's listen backlog instead of in memory.
class BoundedTaskQueue : public httplib::TaskQueue {
 public:
  BoundedTaskQueue(int threads, std::size_t capacity) : capacity_(capacity) {
    for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Work(); });
  }
  ~BoundedTaskQueue() override { shutdown(); }

  void enqueue(std::function<void()> fn) override {
    std::unique_lock lock(mu_);
    not_full_.wait(lock, [&] { return tasks_.size() < capacity_ || stop_; });
    if (stop_) return;
    tasks_.push_back(std::move(fn));
    not_empty_.notify_one();
  }
  void shutdown() override {
    {
      std::lock_guard lock(mu_);
      if (stop_) return;
      stop_ = true;
    }
    not_empty_.notify_all();
    not_full_.notify_all();
    for (auto& t : threads_) t.join();
  }

 private:
  void Work() {
    while (true) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mu_);
        not_empty_.wait(lock, [&] { return !tasks_.empty() || stop_; });
        if (tasks_.empty()) return;  // stopping, and nothing left to close
        fn = std::move(tasks_.front());
        tasks_.pop_front();
        not_full_.notify_one();
      }
      fn();
    }
  }
  const std::size_t capacity_;
  std::mutex mu_;
  std::condition_variable not_empty_, not_full_;
  std::deque<std::function<void()>> tasks_;  // at most capacity_
  std::vector<std::thread> threads_;
  bool stop_ = false;
};

// One request waiting for, or being run by, a worker.
struct Job {
  const InferRequest* request = nullptr;
  InferResponse* response = nullptr;
  bool done = false;
};

// Requests waiting for a detector: at most `depth`, else the caller answers 503.
class InferenceQueue {
 public:
  explicit InferenceQueue(std::size_t depth) : depth_(depth) {}
  bool TryPush(Job* job) {
    std::lock_guard lock(mu_);
    if (stop_ || jobs_.size() >= depth_) return false;
    jobs_.push_back(job);
    cv_.notify_all();
    return true;
  }
  // Worker side: the next job, or nullptr when stopping.
  Job* Pop() {
    std::unique_lock lock(mu_);
    cv_.wait(lock, [&] { return !jobs_.empty() || stop_; });
    if (jobs_.empty()) return nullptr;
    Job* j = jobs_.front();
    jobs_.pop_front();
    return j;
  }
  void Complete(Job* job) {
    std::lock_guard lock(mu_);
    job->done = true;
    done_cv_.notify_all();
  }
  void Wait(Job* job) {
    std::unique_lock lock(mu_);
    done_cv_.wait(lock, [&] { return job->done; });
  }
  void Stop() {
    std::lock_guard lock(mu_);
    stop_ = true;
    cv_.notify_all();
  }

 private:
  const std::size_t depth_;
  std::mutex mu_;
  std::condition_variable cv_, done_cv_;
  std::deque<Job*> jobs_;
  bool stop_ = false;
};

// What a request's log line says besides the request and response.
struct RequestInfo {
  Clock::time_point start = Clock::now();
  bool timed = true;  // false for errors httplib answers before any handler runs
  bool infer = false;
  std::size_t images = 0, detections = 0;
  std::string vehicle;  // the token's client, or the vehicle the request names; "": unknown
  std::string camera;
};

// One vehicle's (or other client's) share of /metrics.
struct ClientStats {
  std::map<int, std::uint64_t> requests;  // by HTTP status
  std::uint64_t images = 0, received_bytes = 0, sent_bytes = 0;
  prometheus::LatencyHistogram infer;
};

void SetError(httplib::Response& res, int status, std::string_view message) {
  res.status = status;
  res.set_content(EncodeError(message), "application/json");
}

}  // namespace

class Server::Impl {
 public:
  explicit Impl(const ServerOptions& o) : options(o), queue(o.queue_depth) {}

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
      queue.Complete(job);
    }
  }

  std::shared_ptr<const TokenTable> Tokens() {
    std::lock_guard lock(tokens_mu);
    return tokens;
  }

  // Checks the bearer token; on success `info.vehicle` is its client's name
  // ("" for the shared token).
  bool Authorized(const httplib::Request& req, httplib::Response& res, RequestInfo& info) {
    const std::shared_ptr<const TokenTable> table = Tokens();
    if (!table) return true;  // allow_no_token
    const std::string h = req.get_header_value("Authorization");
    constexpr std::string_view kBearer = "Bearer ";
    if (h.size() > kBearer.size() && std::string_view(h).substr(0, kBearer.size()) == kBearer) {
      if (auto who = table->Find(std::string_view(h).substr(kBearer.size()))) {
        info.vehicle = std::move(*who);
        return true;
      }
    }
    res.set_header("WWW-Authenticate", "Bearer");
    SetError(res, 401, h.empty() ? "missing bearer token" : "bearer token refused");
    return false;
  }

  bool KnownModel(const httplib::Request& req, httplib::Response& res) {
    if (req.matches[1] == options.model_name) return true;
    SetError(res, 404,
             "unknown model '" + std::string(req.matches[1]) + "' (this server has '" +
                 options.model_name + "')");
    return false;
  }

  void Infer(const httplib::Request& req, httplib::Response& res, RequestInfo& info) {
    info.infer = true;
    if (!Authorized(req, res, info) || !KnownModel(req, res)) return;
    std::optional<std::string_view> header_length;
    std::string hl;
    if (req.has_header(std::string(kHeaderLengthField))) {
      hl = req.get_header_value(std::string(kHeaderLengthField));
      header_length = hl;
    }
    auto parsed = ParseInferRequest(req.body, header_length, options.limits);
    if (!parsed.ok()) {
      SetError(res, parsed.status().code() == Code::kTooLarge ? 413 : 400,
               parsed.status().message());
      return;
    }
    const std::string& named = parsed->from.vehicle_id;
    if (!named.empty() && !info.vehicle.empty() && named != info.vehicle) {
      SetError(res, 403,
               "the bearer token is '" + info.vehicle + "''s, the request names vehicle '" + named +
                   "'");
      return;
    }
    if (info.vehicle.empty()) info.vehicle = named;
    info.camera = parsed->from.camera;
    InferResponse resp;
    resp.model_name = options.model_name;
    resp.model_version = version;
    resp.id = parsed->id;
    Job job{&*parsed, &resp, false};
    if (!queue.TryPush(&job)) {
      res.set_header("Retry-After", std::to_string(options.retry_after_s));
      SetError(res, 503,
               "inference queue full (" + std::to_string(options.queue_depth) + " waiting)");
      return;
    }
    queue.Wait(&job);
    info.images = parsed->images.size();
    info.detections = resp.detections.size();
    Encoded e = EncodeInferResponse(resp, parsed->binary_output);
    if (e.header_length) {
      res.set_header(std::string(kHeaderLengthField), std::to_string(*e.header_length));
      res.set_content(std::move(e.body), "application/octet-stream");
    } else {
      res.set_content(std::move(e.body), "application/json");
    }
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

  void Count(const httplib::Request& req, int status, const httplib::Response& res,
             const RequestInfo& info) {
    std::lock_guard lock(stats_mu);
    ClientStats& s = StatsFor(info.vehicle);
    ++s.requests[status];
    s.images += info.images;
    s.received_bytes += req.body.size();
    s.sent_bytes += res.body.size();
    if (info.infer && info.timed)
      s.infer.Observe(static_cast<std::uint64_t>(
          std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - info.start).count()));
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
                 "From an infer request's arrival to its answer, by vehicle.");
    for (const auto& [vehicle, s] : stats)
      prometheus::AppendHistogram(out, "framescope_oracle_infer_duration_seconds",
                                  "vehicle=\"" + LabelValue(vehicle) + "\"", s->infer);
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

  void Log(const httplib::Request& req, const httplib::Response& res, const RequestInfo& info) {
    // A handler that set no status succeeded: httplib sends 200 after it returns.
    const int status = res.status == -1 ? 200 : res.status;
    Count(req, status, res, info);
    if (!options.log) return;
    char latency[32] = "-";
    if (info.timed)
      std::snprintf(latency, sizeof latency, "%.1f",
                    std::chrono::duration<double, std::milli>(Clock::now() - info.start).count());
    char line[640];
    std::snprintf(line, sizeof line,
                  "%s %s %d images=%zu detections=%zu bytes_in=%zu bytes_out=%zu latency_ms=%s "
                  "from=%s vehicle=%s camera=%s",
                  req.method.c_str(), req.path.substr(0, 128).c_str(), status, info.images,
                  info.detections, req.body.size(), res.body.size(), latency,
                  req.remote_addr.c_str(), info.vehicle.empty() ? "-" : info.vehicle.c_str(),
                  info.camera.empty() ? "-" : info.camera.c_str());
    options.log(line);
  }

  // Wraps a handler so that it logs one line when it is done, whatever path it took.
  template <typename F>
  httplib::Server::Handler Logged(F handler) {
    return [this, handler](const httplib::Request& req, httplib::Response& res) {
      RequestInfo info;
      handler(req, res, info);
      Log(req, res, info);
    };
  }

  static constexpr const char* kUnknownVehicle = "-";      // unauthenticated, or never named
  static constexpr const char* kOtherVehicles = "_other";  // no identity starts with '_'

  ServerOptions options;
  std::string version;
  double start_time_seconds = 0;
  // Null only with allow_no_token. Replaced whole by ReloadTokens; a request
  // keeps the table it started with (shared_ptr copy under the lock).
  std::mutex tokens_mu;
  std::shared_ptr<const TokenTable> tokens;
  std::mutex stats_mu;
  std::map<std::string, std::unique_ptr<ClientStats>> stats;  // at most kMaxMetricVehicles + 1
  InferenceQueue queue;
  std::vector<std::unique_ptr<Detector>> detectors;
  std::vector<std::thread> workers;
  std::unique_ptr<httplib::SSLServer> http;
  int port = 0;
  // Stop before Run listened: httplib 0.11's stop() does nothing until its
  // listen loop runs, so Run checks this first and Stop waits for the loop.
  std::atomic<bool> stop_requested{false};
  std::atomic<bool> run_returned{false};
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Server::~Server() {
  Stop();
  impl_->queue.Stop();
  for (auto& w : impl_->workers) w.join();
}

Result<std::unique_ptr<Server>> Server::Create(const ServerOptions& o) {
  if (o.token.empty() && o.tokens_file.empty() && !o.allow_no_token)
    return InvalidArgument("no bearer token configured (refusing to serve without one)");
  if (!o.token.empty() && !o.tokens_file.empty())
    return InvalidArgument("a shared token and a tokens file: choose one");
  if (o.workers < 1 || o.queue_depth < 1 || o.connection_threads < 1)
    return InvalidArgument("workers, queue depth and connection threads must be >= 1");
  auto impl = std::make_unique<Impl>(o);
  impl->start_time_seconds =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  if (!o.tokens_file.empty()) {
    auto table = TokenTable::Load(o.tokens_file);
    if (!table.ok()) return table.status();
    impl->tokens = std::make_shared<const TokenTable>(std::move(table).value());
  } else if (!o.token.empty()) {
    impl->tokens = std::make_shared<const TokenTable>(TokenTable::Shared(o.token));
  }
  DetectorOptions detector = o.detector;
  for (int i = 0; i < o.workers; ++i) {
    auto d = Detector::Load(detector);
    if (!d.ok()) return d.status();
    detector.version = (*d)->version();  // the rest need not hash the file again
    impl->detectors.push_back(std::move(d).value());
  }
  impl->version = impl->detectors[0]->version();
  for (auto* f : {&o.cert_file, &o.key_file})
    if (::access(f->c_str(), R_OK) != 0) return ErrnoStatus("TLS: cannot read '" + *f + "'", errno);
  impl->http = std::make_unique<httplib::SSLServer>(
      o.cert_file.c_str(), o.key_file.c_str(),
      o.client_ca_file.empty() ? nullptr : o.client_ca_file.c_str());
  if (!impl->http->is_valid())
    return InvalidArgument(
        "TLS: '" + o.cert_file + "' and '" + o.key_file + "' are not a usable certificate and key" +
        (o.client_ca_file.empty() ? "" : " (or '" + o.client_ca_file + "' is not a CA bundle)"));
  Impl* m = impl.get();
  httplib::SSLServer& http = *m->http;
  http.new_task_queue = [threads = o.connection_threads] {
    return new BoundedTaskQueue(threads, static_cast<std::size_t>(threads) * 4);
  };
  http.set_payload_max_length(o.max_body_bytes);
  http.set_read_timeout(o.read_timeout_s, 0);
  http.set_write_timeout(o.read_timeout_s, 0);
  http.set_keep_alive_max_count(1000);
  http.set_tcp_nodelay(true);
  http.set_error_handler([m](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler's own error: it logs it
    const char* what = res.status == 413   ? "request body too large"
                       : res.status == 404 ? "no such endpoint"
                       : res.status == 400 ? "malformed HTTP request"
                                           : "error";
    SetError(res, res.status, what);
    RequestInfo info;
    info.timed = false;  // httplib answered before any handler ran
    m->Log(req, res, info);
  });
  http.set_exception_handler([](const httplib::Request&, httplib::Response& res,
                                std::exception_ptr) { SetError(res, 500, "internal error"); });
  using Req = const httplib::Request&;
  using Res = httplib::Response&;
  http.Get("/v2/health/live", m->Logged([](Req, Res res, RequestInfo&) { res.status = 200; }));
  http.Get("/v2/health/ready", m->Logged([](Req, Res res, RequestInfo&) { res.status = 200; }));
  http.Get("/v2", m->Logged([m](Req req, Res res, RequestInfo& info) {
    if (!m->Authorized(req, res, info)) return;
    res.set_content(std::string(R"({"name":"framescope-oracle","version":")") + Version() +
                        R"(","extensions":["binary_tensor_data"]})",
                    "application/json");
  }));
  http.Get("/metrics", m->Logged([m](Req req, Res res, RequestInfo& info) {
    if (!m->Authorized(req, res, info)) return;
    res.set_content(m->MetricsText(), "text/plain; version=0.0.4; charset=utf-8");
  }));
  http.Get(R"(/v2/models/([^/]+))", m->Logged([m](Req req, Res res, RequestInfo& info) {
    if (!m->Authorized(req, res, info) || !m->KnownModel(req, res)) return;
    std::string meta =
        R"({"name":")" + m->options.model_name + R"(","versions":[")" + m->version +
        R"("],"platform":"framescope-oracle","inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[-1]}],)"
        R"("outputs":[{"name":"DETECTIONS","datatype":"FP32","shape":[-1,7]},)"
        R"({"name":"ERRORS","datatype":"BYTES","shape":[-1]}]})";
    res.set_content(meta, "application/json");
  }));
  http.Get(R"(/v2/models/([^/]+)/ready)", m->Logged([m](Req req, Res res, RequestInfo& info) {
    if (m->Authorized(req, res, info) && m->KnownModel(req, res)) res.status = 200;
  }));
  http.Post(R"(/v2/models/([^/]+)/infer)",
            m->Logged([m](Req req, Res res, RequestInfo& info) { m->Infer(req, res, info); }));

  if (o.port == 0) {
    m->port = http.bind_to_any_port(o.host);
    if (m->port <= 0) return Unavailable("cannot bind " + o.host + " to a free port");
  } else {
    if (!http.bind_to_port(o.host, o.port))
      return ErrnoStatus("cannot bind " + o.host + ":" + std::to_string(o.port), errno);
    m->port = o.port;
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
  auto table = TokenTable::Load(impl_->options.tokens_file);
  if (!table.ok()) return table.status();
  auto fresh = std::make_shared<const TokenTable>(std::move(table).value());
  const std::size_t n = fresh->size();
  std::lock_guard lock(impl_->tokens_mu);
  impl_->tokens = std::move(fresh);
  return n;
}

Status Server::Run() {
  // Seq_cst with Stop's: either Run sees the request, or Stop sees the
  // loop running (or Run returned) and stops it.
  const bool ok = impl_->stop_requested.load() || impl_->http->listen_after_bind();
  impl_->run_returned.store(true);
  if (!ok) return Unavailable("the server stopped listening");
  return Status::Ok();
}

void Server::Stop() {
  impl_->stop_requested.store(true);
  // Bounded: Run may never be called at all.
  for (int i = 0; i < 10000 && !impl_->http->is_running() && !impl_->run_returned.load(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  impl_->http->stop();
}

}  // namespace framescope::oracle
