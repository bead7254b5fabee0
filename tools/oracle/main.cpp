// framescope-oracle: the reference labelling oracle (Open Inference Protocol
// over HTTPS, CenterNet detector). See docs/oracle-protocol.md.
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "framescope/base/command_line.h"
#include "framescope/oracle/client.h"
#include "framescope/oracle/server.h"

namespace {

void LogLine(int priority, std::string_view line) {
  std::string s = "<" + std::to_string(priority) + ">framescope-oracle: ";
  s.append(line);
  s += '\n';
  // One write per line: lines from the event-loop threads never interleave.
  (void)!::write(STDERR_FILENO, s.data(), s.size());
}

bool ParseInt(const char* text, long long lo, long long hi, long long& out) {
  char* end = nullptr;
  errno = 0;
  out = std::strtoll(text, &end, 10);
  return errno == 0 && end && *end == 0 && end != text && out >= lo && out <= hi;
}

}  // namespace

int main(int argc, char** argv) {
  framescope::oracle::ServerOptions o;
  std::string listen = "127.0.0.1:8443", token_file, tokens_file, port_file, models_dir, model;
  bool no_token = false;
  CLI::App app{
      "framescope-oracle: the reference labelling oracle, Open Inference Protocol over "
      "HTTPS with the CenterNet detector (docs/oracle-protocol.md)",
      "framescope-oracle"};
  app.add_option("--listen", listen, "HOST:PORT to serve on (port 0: any free port)")
      ->capture_default_str();
  app.add_option("--port-file", port_file,
                 "write the port actually bound to FILE (for scripts and tests)");
  app.add_option("--cert", o.cert_file, "server certificate chain (PEM)")->required();
  app.add_option("--key", o.key_file, "server private key (PEM)")->required();
  app.add_option("--client-ca", o.client_ca_file,
                 "require client certificates signed by this CA (mTLS)");
  app.add_option("--token-file", token_file,
                 "the bearer token every client sends, or one per client as 'NAME TOKEN' lines, "
                 "reread on SIGHUP (docs/oracle-protocol.md); default: the systemd credential "
                 "oracle-token");
  auto* no_token_opt = app.add_flag("--no-token", no_token, "serve without a token (lab use)");
  app.get_option("--token-file")->excludes(no_token_opt);
  app.add_option("--model", model, "centernet.onnx (default: MODELS_DIR/centernet.onnx)");
  app.add_option("--models-dir", models_dir,
                 "default $FRAMESCOPE_MODELS_DIR or the installed models");
  app.add_option("--model-name", o.model_name, "name in /v2/models/NAME")->capture_default_str();
  app.add_option("--score-threshold", o.detector.score_threshold, "lowest detection score returned")
      ->check(CLI::Range(0.0f, 1.0f))
      ->capture_default_str();
  app.add_option("--workers", o.workers, "inference threads, one detector each")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--queue", o.queue_depth, "requests that may wait for a worker before 503")
      ->check(CLI::Range(std::size_t{1}, std::size_t{4096}))
      ->capture_default_str();
  app.add_option("--threads", o.http_threads,
                 "HTTP event-loop threads, each serving many connections")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--max-connections", o.max_connections, "open connections at most, all clients")
      ->check(CLI::Range(1, 65536))
      ->capture_default_str();
  app.add_option("--max-connections-per-address", o.max_connections_per_address,
                 "open connections at most from one client address")
      ->check(CLI::Range(1, 65536))
      ->capture_default_str();
  app.add_option("--header-timeout", o.header_timeout_s,
                 "seconds for the TLS handshake and a request's headers")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  app.add_option("--body-timeout", o.body_timeout_s, "seconds for a request's whole body")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  app.add_option("--max-batch", o.limits.max_images, "images per request before 413")
      ->check(CLI::Range(std::size_t{1}, std::size_t{4096}))
      ->capture_default_str();
  app.add_option("--max-body-bytes", o.max_body_bytes, "request body limit before 413")
      ->check(CLI::Range(std::size_t{1024}, std::size_t{1} << 32))
      ->capture_default_str();
  app.add_option("--max-buffered-bytes", o.max_buffered_bytes,
                 "request body bytes held at once, all connections, before 503")
      ->check(CLI::Range(std::size_t{1024}, std::size_t{1} << 36))
      ->capture_default_str();
  app.add_option("--retry-after", o.retry_after_s, "Retry-After of a 503, in seconds")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  if (auto exit = framescope::ParseCommandLine(app, argc, argv)) return *exit;
  const auto colon = listen.rfind(':');
  long long port = 0;
  if (colon == std::string::npos || !ParseInt(listen.c_str() + colon + 1, 0, 65535, port)) {
    std::fprintf(stderr, "framescope-oracle: --listen %s: expected HOST:PORT\n", listen.c_str());
    return 2;
  }
  o.host = listen.substr(0, colon);
  o.port = static_cast<int>(port);
  if (!no_token) tokens_file = framescope::oracle::TokensFileIfTable(token_file);
  if (!tokens_file.empty()) {
    o.tokens_file = tokens_file;
  } else if (!no_token) {
    auto token = framescope::oracle::LoadToken(token_file);
    if (!token.ok() || token->empty()) {
      std::fprintf(stderr, "framescope-oracle: %s\n",
                   token.ok() ? "no token: pass --token-file FILE (or --no-token for lab use)"
                              : token.status().message().c_str());
      return 1;
    }
    o.token = std::move(token).value();
  } else {
    o.allow_no_token = true;
    LogLine(4, "--no-token: serving without authentication (lab use only)");
  }
  if (model.empty()) {
    if (models_dir.empty()) {
      const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
      models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
    }
    model = models_dir + "/centernet.onnx";
  }
  o.detector.model_path = model;
  o.log = [](std::string_view line) { LogLine(6, line); };

  // Signals go to one thread, which stops the server (SIGINT, SIGTERM) or
  // rereads the tokens file (SIGHUP); the other threads never see them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  auto server = framescope::oracle::Server::Create(o);
  if (!server.ok()) {
    std::fprintf(stderr, "framescope-oracle: %s\n", server.status().message().c_str());
    return 1;
  }
  if (!port_file.empty()) {
    FILE* f = std::fopen(port_file.c_str(), "w");
    if (!f || std::fprintf(f, "%d\n", (*server)->port()) < 0 || std::fclose(f) != 0) {
      std::fprintf(stderr, "framescope-oracle: --port-file %s: %s\n", port_file.c_str(),
                   std::strerror(errno));
      return 1;
    }
  }
  framescope::oracle::Server* raw = server->get();
  std::thread stopper([raw, signals] {
    int sig = 0;
    while (sigwait(&signals, &sig) == 0 && sig == SIGHUP) {
      auto n = raw->ReloadTokens();
      if (n.ok())
        LogLine(5, "tokens reloaded: " + std::to_string(*n) + " clients");
      else
        LogLine(3, "tokens not reloaded, keeping the old ones: " + n.status().message());
    }
    LogLine(5, std::string(strsignal(sig)) + ": stopping");
    raw->Stop();
  });
  stopper.detach();  // ends with the process; Stop is idempotent
  LogLine(5, "serving model " + o.model_name + " (" + (*server)->model_version() + ") on https://" +
                 o.host + ":" + std::to_string((*server)->port()) + ", " +
                 std::to_string(o.workers) + " workers, queue " + std::to_string(o.queue_depth) +
                 (o.client_ca_file.empty() ? "" : ", mTLS") +
                 (o.tokens_file.empty() ? "" : ", tokens from " + o.tokens_file));
  framescope::Status s = (*server)->Run();
  if (!s.ok()) {
    std::fprintf(stderr, "framescope-oracle: %s\n", s.message().c_str());
    return 1;
  }
  LogLine(5, "stopped");
  return 0;
}
