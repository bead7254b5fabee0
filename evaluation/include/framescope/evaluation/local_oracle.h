// The labelling oracle a scenario runs against when it names no URL:
// framescope-oracle (the binary next to this one) on a free loopback port,
// over TLS with a certificate made for this run (verified, as the vehicle
// verifies its oracle) and a random bearer token. The process is killed
// and reaped when the LocalOracle goes away.
// Thread-safety: one owner.
#pragma once

#include <sys/types.h>

#include <memory>
#include <string>

#include "framescope/base/status.h"

namespace framescope::evaluation {

class LocalOracle {
 public:
  // `dir` holds the certificate, key, token and the oracle's log; `workers`
  // inference threads. Waits (at most timeout_ms) until it serves.
  static Result<std::unique_ptr<LocalOracle>> Start(const std::string& dir,
                                                    const std::string& models_dir, int workers,
                                                    std::int64_t timeout_ms);
  ~LocalOracle();
  LocalOracle(const LocalOracle&) = delete;
  LocalOracle& operator=(const LocalOracle&) = delete;

  const std::string& url() const { return url_; }
  const std::string& ca_file() const { return ca_file_; }
  const std::string& token_file() const { return token_file_; }
  const std::string& log_file() const { return log_file_; }

 private:
  LocalOracle() = default;
  pid_t pid_ = -1;
  std::string url_, ca_file_, token_file_, log_file_;
};

// A self-signed P-256 certificate for 127.0.0.1 and localhost, valid for
// `days`, written as PEM to cert_path and key_path (the key mode 0600).
Status MakeLoopbackCertificate(const std::string& cert_path, const std::string& key_path, int days);

// A program installed next to this binary (or in the build tree's
// tools/<subdir>/), else `fallback`.
std::string SiblingBinary(const std::string& name, const std::string& subdir,
                          const std::string& fallback);

}  // namespace framescope::evaluation
