// Test helper: a throw-away PKI made with the openssl command, so TLS tests
// run real certificate verification on loopback.
//   ca.pem                    the test CA
//   server.pem, server.key    for "localhost" and 127.0.0.1, signed by the CA
//   client.pem, client.key    a client certificate signed by the CA (mTLS)
//   other-ca.pem              a CA that signed nothing here
//   noip.pem, noip.key        signed by the CA for "localhost" only (host-name checks)
#pragma once

#include <cstdlib>
#include <fstream>
#include <string>

#include "temp_dir.h"

namespace framescope::testing {

class TestPki {
 public:
  TestPki() : dir_("framescope-pki") {
    const std::string d = dir_.path();
    auto run = [&](const std::string& cmd) {
      ok_ = ok_ && std::system(("cd " + d + " && " + cmd + " >/dev/null 2>&1").c_str()) == 0;
    };
    const std::string ec = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
    run("openssl req -x509 " + ec +
        " -keyout ca.key -out ca.pem -days 2 -subj /CN=framescope-test-ca");
    run("openssl req -x509 " + ec +
        " -keyout other-ca.key -out other-ca.pem -days 2 -subj /CN=other-ca");
    auto leaf = [&](const std::string& name, const std::string& cn, const std::string& san) {
      run("openssl req " + ec + " -keyout " + name + ".key -out " + name + ".csr -subj /CN=" + cn);
      std::ofstream(d + "/" + name + ".ext") << "subjectAltName=" << san << "\n";
      run("openssl x509 -req -in " + name +
          ".csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 "
          "-extfile " +
          name + ".ext -out " + name + ".pem");
    };
    leaf("server", "localhost", "DNS:localhost,IP:127.0.0.1");
    leaf("noip", "localhost", "DNS:localhost");
    leaf("client", "framescope-vehicle", "DNS:framescope-vehicle");
    std::ofstream(d + "/token") << "test-token-0123456789abcdef\n";
  }
  bool ok() const { return ok_; }
  std::string path(const std::string& file) const { return dir_.path() + "/" + file; }
  static std::string token() { return "test-token-0123456789abcdef"; }

 private:
  TempDir dir_;
  bool ok_ = true;
};

}  // namespace framescope::testing
