// framescope-oracle: the reference labelling oracle (Open Inference Protocol
// over HTTPS, CenterNet detector). See docs/oracle-protocol.md.
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "framescope/oracle/client.h"
#include "framescope/oracle/server.h"

namespace {

constexpr const char* kUsage =
    "usage: framescope-oracle --cert FILE --key FILE [options]\n"
    "  --listen HOST:PORT     address to serve on (default 127.0.0.1:8443; port 0: any free port)\n"
    "  --port-file FILE       write the port actually bound to FILE (for scripts and tests)\n"
    "  --cert FILE --key FILE server certificate chain and private key (PEM)\n"
    "  --client-ca FILE       require client certificates signed by this CA (mTLS)\n"
    "  --token-file FILE      bearer token clients must send (default: the systemd credential\n"
    "                         oracle-token); --no-token serves without one (lab use)\n"
    "  --model FILE           centernet.onnx (default: MODELS_DIR/centernet.onnx)\n"
    "  --models-dir DIR       default $FRAMESCOPE_MODELS_DIR or the installed models\n"
    "  --model-name NAME      name in /v2/models/NAME (default framescope-oracle)\n"
    "  --score-threshold X    lowest detection score returned (default 0.3)\n"
    "  --workers N            inference threads, one detector each (default 2)\n"
    "  --queue N              requests that may wait for a worker before 503 (default 8)\n"
    "  --threads N            HTTP connection threads (default 32)\n"
    "  --max-batch N          images per request before 413 (default 64)\n"
    "  --max-body-bytes N     request body limit before 413 (default 67108864)\n"
    "  --retry-after S        Retry-After of a 503 (default 1)\n";

void LogLine(int priority, std::string_view line) {
  std::string s = "<" + std::to_string(priority) + ">framescope-oracle: ";
  s.append(line);
  s += '\n';
  // One write per line: lines from connection threads never interleave.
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
  std::string listen = "127.0.0.1:8443", token_file, port_file, models_dir, model;
  bool no_token = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "framescope-oracle: %s needs a value\n%s", a.c_str(), kUsage);
        std::exit(2);
      }
      return argv[++i];
    };
    auto number = [&](long long lo, long long hi) {
      const char* v = value();
      long long n = 0;
      if (!ParseInt(v, lo, hi, n)) {
        std::fprintf(stderr, "framescope-oracle: %s %s: must be an integer in [%lld, %lld]\n",
                     a.c_str(), v, lo, hi);
        std::exit(2);
      }
      return n;
    };
    if (a == "--listen")
      listen = value();
    else if (a == "--port-file")
      port_file = value();
    else if (a == "--cert")
      o.cert_file = value();
    else if (a == "--key")
      o.key_file = value();
    else if (a == "--client-ca")
      o.client_ca_file = value();
    else if (a == "--token-file")
      token_file = value();
    else if (a == "--no-token")
      no_token = true;
    else if (a == "--model")
      model = value();
    else if (a == "--models-dir")
      models_dir = value();
    else if (a == "--model-name")
      o.model_name = value();
    else if (a == "--score-threshold") {
      const char* v = value();
      char* end = nullptr;
      double t = std::strtod(v, &end);
      if (!end || *end || !(t >= 0 && t <= 1)) {
        std::fprintf(stderr, "framescope-oracle: --score-threshold %s: must be in [0, 1]\n", v);
        return 2;
      }
      o.detector.score_threshold = static_cast<float>(t);
    } else if (a == "--workers")
      o.workers = static_cast<int>(number(1, 64));
    else if (a == "--queue")
      o.queue_depth = static_cast<std::size_t>(number(1, 4096));
    else if (a == "--threads")
      o.connection_threads = static_cast<int>(number(1, 256));
    else if (a == "--max-batch")
      o.limits.max_images = static_cast<std::size_t>(number(1, 4096));
    else if (a == "--max-body-bytes")
      o.max_body_bytes = static_cast<std::size_t>(number(1024, 1LL << 32));
    else if (a == "--retry-after")
      o.retry_after_s = static_cast<int>(number(1, 3600));
    else if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else {
      std::fprintf(stderr, "framescope-oracle: unknown argument '%s'\n%s", a.c_str(), kUsage);
      return 2;
    }
  }
  if (o.cert_file.empty() || o.key_file.empty()) {
    std::fprintf(stderr, "framescope-oracle: --cert and --key are required\n%s", kUsage);
    return 2;
  }
  const auto colon = listen.rfind(':');
  long long port = 0;
  if (colon == std::string::npos || !ParseInt(listen.c_str() + colon + 1, 0, 65535, port)) {
    std::fprintf(stderr, "framescope-oracle: --listen %s: expected HOST:PORT\n", listen.c_str());
    return 2;
  }
  o.host = listen.substr(0, colon);
  o.port = static_cast<int>(port);
  if (!no_token) {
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

  // Signals go to one thread that stops the server; the rest never see them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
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
    sigwait(&signals, &sig);
    LogLine(5, std::string(strsignal(sig)) + ": stopping");
    raw->Stop();
  });
  stopper.detach();  // ends with the process; Stop is idempotent
  LogLine(5, "serving model " + o.model_name + " (" + (*server)->model_version() + ") on https://" +
                 o.host + ":" + std::to_string((*server)->port()) + ", " +
                 std::to_string(o.workers) + " workers, queue " + std::to_string(o.queue_depth) +
                 (o.client_ca_file.empty() ? "" : ", mTLS"));
  framescope::Status s = (*server)->Run();
  if (!s.ok()) {
    std::fprintf(stderr, "framescope-oracle: %s\n", s.message().c_str());
    return 1;
  }
  LogLine(5, "stopped");
  return 0;
}
