// Test helper: framescope-oracle and framescoped as real child processes
// on loopback, with the test PKI (tls.h). Each object owns its process:
// destroying it kills and reaps what is still running, so a failed
// assertion leaves nothing behind. Needs the test target's FRAMESCOPED,
// FRAMESCOPE_ORACLE and FRAMESCOPE_MODELS_DIR definitions
// (tests/CMakeLists.txt).
// Thread-safety: one test thread.
#pragma once

#include <signal.h>
#include <sys/types.h>

#include <chrono>
#include <string>
#include <vector>

#include "process.h"
#include "tls.h"

namespace framescope::testing {

// The daemon's [oracle] keys that reach an oracle on 127.0.0.1:`port` with
// `pki`'s certificates: url, token_file and ca_file, one per line. The
// section header is the caller's.
inline std::string OracleConfigLines(const TestPki& pki, int port) {
  return "url = \"https://127.0.0.1:" + std::to_string(port) + "\"\ntoken_file = \"" +
         pki.path("token") + "\"\nca_file = \"" + pki.path("ca.pem") + "\"\n";
}

// The oracle as a fleet runs it: TLS with the PKI's server certificate,
// bearer tokens from a file, one inference worker.
class OracleProcess {
 public:
  OracleProcess() = default;
  OracleProcess(const OracleProcess&) = delete;
  OracleProcess& operator=(const OracleProcess&) = delete;
  ~OracleProcess() { Kill(); }

  // Starts it on 127.0.0.1:`port` with `token_file` (empty: the PKI's one
  // token), stderr to `log`, and waits up to 60 s for it to serve. False
  // if it did not (its log says why). A running oracle is killed first.
  bool Start(const TestPki& pki, int port, const std::string& log,
             const std::string& token_file = "") {
    Kill();
    port_ = port;
    log_ = log;
    pid_ = Spawn(FRAMESCOPE_ORACLE,
                 {"--listen", "127.0.0.1:" + std::to_string(port), "--cert", pki.path("server.pem"),
                  "--key", pki.path("server.key"), "--token-file",
                  token_file.empty() ? pki.path("token") : token_file, "--workers", "1"},
                 log, {kModelsEnv});
    return WaitForLog(log, "serving model", std::chrono::seconds(60));
  }

  // SIGKILL and reap; nothing if it is not running.
  void Kill() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    Wait(pid_);
    pid_ = -1;
  }

  // OracleConfigLines for this oracle's port.
  std::string ConfigLines(const TestPki& pki) const { return OracleConfigLines(pki, port_); }

  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  const std::string& log() const { return log_; }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  std::string log_;
};

// framescoped with a config file, its stderr (the journal's lines) in a
// log of its own per start: DIR/daemon-1.log, DIR/daemon-2.log, ...
class DaemonProcess {
 public:
  DaemonProcess() = default;
  DaemonProcess(const DaemonProcess&) = delete;
  DaemonProcess& operator=(const DaemonProcess&) = delete;
  ~DaemonProcess() { Kill(); }

  // Starts `framescoped --config config` with stderr to the next log in
  // `log_dir`; returns at once (wait for the log with WaitForLog). A
  // running daemon is killed first.
  void Start(const std::string& config, const std::string& log_dir) {
    Kill();
    log_ = log_dir + "/daemon-" + std::to_string(++starts_) + ".log";
    pid_ = Spawn(FRAMESCOPED, {"--config", config}, log_, {kModelsEnv});
  }

  // Its exit code (128 + signal when killed by one); -1 if it is not
  // running (never kill(-1) or waitpid(-1): those reach every process).
  int Wait() {
    if (pid_ <= 0) return -1;
    const int rc = framescope::testing::Wait(pid_);
    pid_ = -1;
    return rc;
  }
  // SIGTERM (a clean stop, as systemctl stop sends) and its exit code; -1
  // if it is not running.
  int Stop() {
    if (pid_ <= 0) return -1;
    ::kill(pid_, SIGTERM);
    return Wait();
  }
  // SIGKILL and reap (a crash); nothing if it is not running.
  void Kill() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    Wait();
  }

  pid_t pid() const { return pid_; }
  const std::string& log() const { return log_; }

 private:
  pid_t pid_ = -1;
  int starts_ = 0;
  std::string log_;
};

}  // namespace framescope::testing
