#include "framescope/evaluation/local_oracle.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rand.h>
#include <openssl/x509v3.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <thread>
#include <vector>

#include "framescope/base/durable_file.h"
#include "framescope/base/hex.h"
#include "framescope/evaluation/text_file.h"

namespace framescope::evaluation {
namespace {

template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using PkeyPtr = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using X509Ptr = std::unique_ptr<X509, Deleter<X509, X509_free>>;
void FileClose(FILE* f) {
  std::fclose(f);
}
using FilePtr = std::unique_ptr<FILE, Deleter<FILE, FileClose>>;

Status AddExtension(X509* cert, int nid, const char* value) {
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, cert, cert, nullptr, nullptr, 0);
  X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &ctx, nid, value);
  if (!ext) return Internal(std::string("certificate: cannot make extension ") + value);
  const int ok = X509_add_ext(cert, ext, -1);
  X509_EXTENSION_free(ext);
  return ok == 1 ? Status::Ok() : Internal("certificate: cannot add extension");
}

}  // namespace

Status MakeLoopbackCertificate(const std::string& cert_path, const std::string& key_path,
                               int days) {
  PkeyPtr key(EVP_EC_gen("P-256"));
  if (!key) return Internal("certificate: cannot generate a P-256 key");
  X509Ptr cert(X509_new());
  if (!cert) return Internal("certificate: out of memory");
  X509_set_version(cert.get(), 2);
  unsigned char serial[16];
  if (RAND_bytes(serial, sizeof serial) != 1) return Internal("certificate: no randomness");
  serial[0] &= 0x7f;  // a positive serial
  BIGNUM* bn = BN_bin2bn(serial, sizeof serial, nullptr);
  BN_to_ASN1_INTEGER(bn, X509_get_serialNumber(cert.get()));
  BN_free(bn);
  X509_gmtime_adj(X509_getm_notBefore(cert.get()), -3600);
  X509_gmtime_adj(X509_getm_notAfter(cert.get()), 86400L * days);
  X509_set_pubkey(cert.get(), key.get());
  X509_NAME* name = X509_get_subject_name(cert.get());
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC,
                             reinterpret_cast<const unsigned char*>("framescope-eval oracle"), -1,
                             -1, 0);
  X509_set_issuer_name(cert.get(), name);
  FS_RETURN_IF_ERROR(AddExtension(cert.get(), NID_subject_alt_name, "IP:127.0.0.1,DNS:localhost"));
  FS_RETURN_IF_ERROR(AddExtension(cert.get(), NID_basic_constraints, "critical,CA:TRUE"));
  if (X509_sign(cert.get(), key.get(), EVP_sha256()) == 0)
    return Internal("certificate: cannot sign");
  {
    const int fd = ::open(key_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd < 0) return ErrnoStatus("cannot write '" + key_path + "'", errno);
    FilePtr f(::fdopen(fd, "w"));
    if (!f) {
      ::close(fd);
      return ErrnoStatus("cannot write '" + key_path + "'", errno);
    }
    if (PEM_write_PrivateKey(f.get(), key.get(), nullptr, nullptr, 0, nullptr, nullptr) != 1)
      return IoError("cannot write the key to '" + key_path + "'");
  }
  FilePtr f(std::fopen(cert_path.c_str(), "w"));
  if (!f) return ErrnoStatus("cannot write '" + cert_path + "'", errno);
  if (PEM_write_X509(f.get(), cert.get()) != 1)
    return IoError("cannot write the certificate to '" + cert_path + "'");
  return Status::Ok();
}

std::string SiblingBinary(const std::string& name, const std::string& subdir,
                          const std::string& fallback) {
  char self[4096];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) return fallback;
  const std::filesystem::path dir = std::filesystem::path(std::string(self, n)).parent_path();
  for (const auto& p : {dir / name, dir.parent_path() / subdir / name})
    if (::access(p.c_str(), X_OK) == 0) return p.string();
  return fallback;
}

Result<std::unique_ptr<LocalOracle>> LocalOracle::Start(const std::string& dir,
                                                        const std::string& models_dir, int workers,
                                                        std::int64_t timeout_ms) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return IoError("cannot create '" + dir + "': " + ec.message());
  std::unique_ptr<LocalOracle> o(new LocalOracle);
  const std::string cert = dir + "/oracle.pem", key = dir + "/oracle.key",
                    port_file = dir + "/oracle.port";
  o->ca_file_ = cert;
  o->token_file_ = dir + "/oracle.token";
  o->log_file_ = dir + "/oracle.log";
  FS_RETURN_IF_ERROR(MakeLoopbackCertificate(cert, key, 30));
  std::uint8_t raw[24];
  if (RAND_bytes(raw, sizeof raw) != 1) return Internal("oracle token: no randomness");
  const std::string token = LowerHex(raw);
  {
    const int fd = ::open(o->token_file_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd < 0) return ErrnoStatus("cannot write '" + o->token_file_ + "'", errno);
    const bool ok = ::write(fd, token.data(), token.size()) == static_cast<ssize_t>(token.size());
    ::close(fd);
    if (!ok) return ErrnoStatus("cannot write '" + o->token_file_ + "'", errno);
  }
  ::unlink(port_file.c_str());
  const std::string binary =
      SiblingBinary("framescope-oracle", "oracle", "/usr/bin/framescope-oracle");
  std::vector<std::string> args = {
      binary,         "--listen",     "127.0.0.1:0", "--port-file", port_file,
      "--cert",       cert,           "--key",       key,           "--token-file",
      o->token_file_, "--models-dir", models_dir,    "--workers",   std::to_string(workers)};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const int log = ::open(o->log_file_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (log < 0) return ErrnoStatus("cannot write '" + o->log_file_ + "'", errno);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(log);
    return ErrnoStatus("cannot start framescope-oracle", errno);
  }
  if (pid == 0) {
    ::dup2(log, STDERR_FILENO);
    const int null = ::open("/dev/null", O_RDWR);
    ::dup2(null, STDIN_FILENO);
    ::dup2(null, STDOUT_FILENO);
    ::execv(argv[0], argv.data());
    std::fprintf(stderr, "cannot run '%s': %s\n", argv[0], std::strerror(errno));
    ::_exit(127);
  }
  ::close(log);
  o->pid_ = pid;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      o->pid_ = -1;
      return Unavailable("framescope-oracle (" + binary +
                         ") exited before serving: " + ReadText(o->log_file_));
    }
    const std::string port = ReadText(port_file);
    if (!port.empty() && port.back() == '\n' &&
        ReadText(o->log_file_).find("serving model") != std::string::npos) {
      o->url_ = "https://127.0.0.1:" + port.substr(0, port.size() - 1);
      return o;
    }
    if (std::chrono::steady_clock::now() > deadline)
      return Unavailable("framescope-oracle did not serve within " + std::to_string(timeout_ms) +
                         " ms; its log: " + o->log_file_);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

LocalOracle::~LocalOracle() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGTERM);
  int status = 0;
  for (int i = 0; i < 100; ++i) {
    if (::waitpid(pid_, &status, WNOHANG) == pid_) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, &status, 0);
}

}  // namespace framescope::evaluation
