#include "framescope/oracle/client.h"

#include <curl/curl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <cstdlib>
#include <mutex>

#include "framescope/base/read_file.h"
#include "framescope/base/version.h"

namespace framescope::oracle {
namespace {

using Clock = std::chrono::steady_clock;

struct CurlEasyCloser {
  void operator()(CURL* c) const { curl_easy_cleanup(c); }
};
struct SlistCloser {
  void operator()(curl_slist* l) const { curl_slist_free_all(l); }
};

std::string Trimmed(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  std::size_t i = 0;
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

}  // namespace

class Client::Impl {
 public:
  ClientOptions options;
  std::unique_ptr<CURL, CurlEasyCloser> curl;
  std::unique_ptr<curl_slist, SlistCloser> auth_header;  // holds the token: never printed
  std::string infer_url, ready_url;
  std::string user_agent;      // CURLOPT_USERAGENT keeps a pointer to it
  std::uint64_t requests = 0;  // infer requests so far: their ids
  // Per transfer.
  std::string body;
  std::optional<std::string> header_length;
  bool overflow = false;
  char error[CURL_ERROR_SIZE] = {};

  static std::size_t OnBody(char* data, std::size_t size, std::size_t n, void* self) {
    auto* m = static_cast<Impl*>(self);
    const std::size_t bytes = size * n;
    if (m->body.size() + bytes > m->options.max_response_bytes) {
      m->overflow = true;
      return 0;  // aborts the transfer
    }
    m->body.append(data, bytes);
    return bytes;
  }

  static std::size_t OnHeader(char* data, std::size_t size, std::size_t n, void* self) {
    auto* m = static_cast<Impl*>(self);
    std::string_view line(data, size * n);
    const std::string_view field = kHeaderLengthField;
    if (line.size() > field.size() && line[field.size()] == ':') {
      bool same = true;
      for (std::size_t i = 0; i < field.size() && same; ++i)
        same = std::tolower(static_cast<unsigned char>(line[i])) ==
               std::tolower(static_cast<unsigned char>(field[i]));
      if (same) m->header_length = Trimmed(std::string(line.substr(field.size() + 1)));
    }
    return size * n;
  }

  static int OnProgress(void* self, curl_off_t, curl_off_t, curl_off_t, curl_off_t) {
    auto* m = static_cast<Impl*>(self);
    // Relaxed: a stop request orders no data; the transfer just ends sooner.
    return m->options.cancel && m->options.cancel->load(std::memory_order_relaxed) ? 1 : 0;
  }

  // Runs the transfer set up on `curl` and fills the wire facts of `r`.
  void Perform(Reply& r) {
    body.clear();
    header_length.reset();
    overflow = false;
    error[0] = 0;
    CURL* c = curl.get();
    const auto t0 = Clock::now();
    CURLcode rc = curl_easy_perform(c);
    r.latency_ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0).count();
    long code = 0;
    curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &code);
    r.http_status = static_cast<int>(code);
    long request_header_bytes = 0, response_header_bytes = 0;
    curl_off_t up = 0, down = 0, retry_after = 0;
    curl_easy_getinfo(c, CURLINFO_REQUEST_SIZE, &request_header_bytes);
    curl_easy_getinfo(c, CURLINFO_HEADER_SIZE, &response_header_bytes);
    curl_easy_getinfo(c, CURLINFO_SIZE_UPLOAD_T, &up);
    curl_easy_getinfo(c, CURLINFO_SIZE_DOWNLOAD_T, &down);
    // A small POST body goes out in the same buffer as the headers, and then
    // CURLINFO_REQUEST_SIZE already counts it; a large one does not.
    r.bytes_up = request_header_bytes >= up ? request_header_bytes : request_header_bytes + up;
    r.bytes_down = response_header_bytes + down;
    if (curl_easy_getinfo(c, CURLINFO_RETRY_AFTER, &retry_after) == CURLE_OK && retry_after > 0)
      r.retry_after_s = retry_after;
    if (rc != CURLE_OK) {
      std::string why = error[0] ? error : curl_easy_strerror(rc);
      if (overflow) why = "response over " + std::to_string(options.max_response_bytes) + " bytes";
      const bool tls_refused = rc == CURLE_PEER_FAILED_VERIFICATION ||
                               rc == CURLE_SSL_CACERT_BADFILE || rc == CURLE_SSL_CERTPROBLEM ||
                               rc == CURLE_SSL_ISSUER_ERROR;
      const std::string what = "oracle " + options.url + ": " + why;
      r.status = tls_refused ? PermissionDenied("TLS refused: " + what) : Unavailable(what);
      if (rc == CURLE_ABORTED_BY_CALLBACK && !overflow)
        r.status = Unavailable("oracle " + options.url + ": cancelled (stopping)");
      return;
    }
    if (code == 200) return;
    std::string msg = "oracle answered HTTP " + std::to_string(code) + ": " + ErrorMessageOf(body);
    // A redirect, or no such path or model, says the deployment is not
    // where oracle.url points (a proxy, a model being rolled out), not that
    // these frames are bad: Unavailable keeps them pending, with back-off,
    // and never sends them one by one (docs/oracle-protocol.md, "Errors").
    const bool misrouted = (code >= 300 && code < 400) || code == 404 || code == 405 || code == 421;
    if (misrouted) {
      msg = "oracle answered HTTP " + std::to_string(code);
      char* location = nullptr;
      if (code >= 300 && code < 400 &&
          curl_easy_getinfo(c, CURLINFO_REDIRECT_URL, &location) == CURLE_OK && location)
        msg += " to " + ErrorMessageOf(location);  // printable, at most 200 bytes
      else
        msg += ": " + ErrorMessageOf(body);
      msg += " (a deployment fault: not followed; check oracle.url and oracle.model)";
    }
    if (code == 401 || code == 403)
      r.status = PermissionDenied(msg);
    else if (code == 413)
      r.status = TooLarge(msg);
    else if (misrouted || code == 408 || code == 429 || code >= 500 || code < 200)
      r.status = Unavailable(msg);
    else
      r.status = InvalidArgument(msg);
  }
};

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Client::~Client() = default;

Result<std::unique_ptr<Client>> Client::Create(const ClientOptions& o) {
  static std::once_flag curl_once;  // curl_global_init is not reentrant
  std::call_once(curl_once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
  if (o.url.rfind("https://", 0) != 0 && o.url.rfind("http://", 0) != 0)
    return InvalidArgument("oracle.url = \"" + o.url + "\": must start with https://");
  auto impl = std::make_unique<Impl>();
  impl->options = o;
  std::string base = o.url;
  while (!base.empty() && base.back() == '/') base.pop_back();
  impl->infer_url = base + "/v2/models/" + o.model + "/infer";
  impl->ready_url = base + "/v2/health/ready";
  impl->curl.reset(curl_easy_init());
  CURL* c = impl->curl.get();
  if (!c) return Internal("curl_easy_init failed");
  curl_easy_setopt(c, CURLOPT_ERRORBUFFER, impl->error);
  curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(c, CURLOPT_HTTP_VERSION, static_cast<long>(CURL_HTTP_VERSION_2TLS));
  curl_easy_setopt(c, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(o.connect_timeout_ms));
  curl_easy_setopt(c, CURLOPT_TIMEOUT_MS, static_cast<long>(o.timeout_ms));
  curl_easy_setopt(c, CURLOPT_TCP_KEEPALIVE, 1L);
  curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, &Impl::OnBody);
  curl_easy_setopt(c, CURLOPT_WRITEDATA, impl.get());
  curl_easy_setopt(c, CURLOPT_HEADERFUNCTION, &Impl::OnHeader);
  curl_easy_setopt(c, CURLOPT_HEADERDATA, impl.get());
  curl_easy_setopt(c, CURLOPT_NOPROGRESS, 0L);
  curl_easy_setopt(c, CURLOPT_XFERINFOFUNCTION, &Impl::OnProgress);
  curl_easy_setopt(c, CURLOPT_XFERINFODATA, impl.get());
  curl_easy_setopt(c, CURLOPT_PROTOCOLS_STR, "https,http");
  impl->user_agent = o.user_agent.empty() ? std::string("framescope/") + Version() : o.user_agent;
  curl_easy_setopt(c, CURLOPT_USERAGENT, impl->user_agent.c_str());
  curl_easy_setopt(c, CURLOPT_FOLLOWLOCATION, 0L);  // a redirect must not carry the token elsewhere
  curl_easy_setopt(c, CURLOPT_SSL_VERIFYPEER, o.insecure ? 0L : 1L);
  curl_easy_setopt(c, CURLOPT_SSL_VERIFYHOST, o.insecure ? 0L : 2L);
  if (!o.ca_file.empty()) {
    if (::access(o.ca_file.c_str(), R_OK) != 0)
      return ErrnoStatus("oracle.ca_file = \"" + o.ca_file + "\"", errno);
    curl_easy_setopt(c, CURLOPT_CAINFO, o.ca_file.c_str());
  }
  if (o.client_cert_file.empty() != o.client_key_file.empty())
    return InvalidArgument("oracle.client_cert and oracle.client_key go together");
  for (const std::string* f : {&o.client_cert_file, &o.client_key_file})
    if (!f->empty() && ::access(f->c_str(), R_OK) != 0)
      return ErrnoStatus("oracle client certificate or key '" + *f + "'", errno);
  if (!o.client_cert_file.empty()) {
    curl_easy_setopt(c, CURLOPT_SSLCERT, o.client_cert_file.c_str());
    curl_easy_setopt(c, CURLOPT_SSLKEY, o.client_key_file.c_str());
  }
  curl_slist* headers = nullptr;
  if (!o.token.empty())
    headers = curl_slist_append(headers, ("Authorization: Bearer " + o.token).c_str());
  impl->auth_header.reset(headers);
  curl_easy_setopt(c, CURLOPT_HTTPHEADER, headers);
  return std::unique_ptr<Client>(new Client(std::move(impl)));
}

Reply Client::Infer(std::span<const std::span<const std::uint8_t>> images) {
  Impl& m = *impl_;
  Reply r;
  ++m.requests;
  const std::string id =
      (m.options.from.vehicle_id.empty() ? std::string("request") : m.options.from.vehicle_id) +
      "-" + std::to_string(m.requests);
  Encoded req = EncodeInferRequest(images, /*binary_output=*/true, id, m.options.from);
  CURL* c = m.curl.get();
  // Per-request headers: the shared ones plus the JSON header's length.
  curl_slist* headers = nullptr;
  for (curl_slist* h = m.auth_header.get(); h; h = h->next)
    headers = curl_slist_append(headers, h->data);
  headers = curl_slist_append(headers, "Content-Type: application/octet-stream");
  // A big batch first asks whether the server will take it (100-continue),
  // so that a refusal (401, 413, 503) costs one round trip instead of the
  // body's bytes on a metered uplink; the reference server answers small
  // refused bodies after reading them (docs/oracle-protocol.md, "Limits and
  // hostile clients").
  headers = curl_slist_append(
      headers, req.body.size() > kExpectContinueBytes ? "Expect: 100-continue" : "Expect:");
  headers = curl_slist_append(
      headers,
      (std::string(kHeaderLengthField) + ": " + std::to_string(*req.header_length)).c_str());
  std::unique_ptr<curl_slist, SlistCloser> hold(headers);
  curl_easy_setopt(c, CURLOPT_URL, m.infer_url.c_str());
  curl_easy_setopt(c, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(c, CURLOPT_POST, 1L);
  curl_easy_setopt(c, CURLOPT_POSTFIELDS, req.body.data());
  curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(req.body.size()));
  m.Perform(r);
  curl_easy_setopt(c, CURLOPT_HTTPHEADER, m.auth_header.get());
  if (!r.status.ok()) return r;
  std::optional<std::string_view> hl;
  if (m.header_length) hl = *m.header_length;
  auto parsed = ParseInferResponse(m.body, hl, images.size());
  if (!parsed.ok()) {
    // A 200 that does not parse (truncated, garbled, a proxy's page): the
    // frames are not at fault; try again later.
    r.status = Unavailable("oracle answered 200 with a bad body: " + parsed.status().message());
    return r;
  }
  r.response = std::move(parsed).value();
  return r;
}

Reply Client::Ready() {
  Impl& m = *impl_;
  Reply r;
  CURL* c = m.curl.get();
  curl_easy_setopt(c, CURLOPT_URL, m.ready_url.c_str());
  curl_easy_setopt(c, CURLOPT_HTTPGET, 1L);
  m.Perform(r);
  return r;
}

Result<std::string> LoadToken(const std::string& token_file) {
  std::string path = token_file;
  if (path.empty()) {
    const char* creds = std::getenv("CREDENTIALS_DIRECTORY");
    if (!creds || !*creds) return std::string();
    path = std::string(creds) + "/oracle-token";
    if (::access(path.c_str(), F_OK) != 0) return std::string();
  }
  FS_ASSIGN_OR_RETURN(auto text, ReadFile(path, "oracle token file"));
  std::string token = Trimmed(text);
  // The packaged unit's default credential (SetCredential=oracle-token:none).
  if (token_file.empty() && token == "none") return std::string();
  if (token.empty()) return InvalidArgument("oracle token file '" + path + "' is empty");
  for (char ch : token)
    if (static_cast<unsigned char>(ch) < 0x21 || static_cast<unsigned char>(ch) > 0x7e)
      return InvalidArgument("oracle token file '" + path +
                             "': the token must be printable ASCII without spaces");
  return token;
}

}  // namespace framescope::oracle
