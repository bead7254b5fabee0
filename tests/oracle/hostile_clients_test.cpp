// framescope-oracle's front under hostile clients (issue 21's attack review;
// docs/oracle-protocol.md, "Hostile clients"), over real TLS on loopback.
// Each attack is bounded: at most 40 connections and 60 s. Throughout, a
// well-behaved client's probe must be answered within 2 s, and the memory
// the process holds (HeldBytes) must stay within 64 MiB of what it held
// before the attack.
//
// The attackers connect from 127.0.0.2 (any 127/8 address is loopback), so
// that the per-address limit, which would rightly refuse the well-behaved
// client too if it shared their address, does not hide a stall.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>
#if defined(__SANITIZE_ADDRESS__)
// The sanitizer runtime's own (GCC does not ship its header).
extern "C" std::size_t __sanitizer_get_current_allocated_bytes();
#endif

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "framescope/oracle/server.h"
#include "oracle_support.h"

namespace {

using framescope::testing::RunningServer;
using framescope::testing::TestPki;
using framescope::testing::TestServerOptions;
using namespace framescope::oracle;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

// The memory the process holds. Under AddressSanitizer (the test command's
// build) RSS also counts the allocator's quarantine of freed blocks, which
// grows with any churn, so there the live heap is measured instead
// (libmicrohttpd's and GnuTLS's allocations go through the same allocator);
// elsewhere it is VmRSS.
long HeldBytes() {
#if defined(__SANITIZE_ADDRESS__)
  return static_cast<long>(__sanitizer_get_current_allocated_bytes());
#else
  std::ifstream in("/proc/self/status");
  std::string key;
  long kb = 0;
  while (in >> key) {
    if (key == "VmRSS:") {
      in >> kb;
      return kb * 1024;
    }
    in.ignore(1 << 12, '\n');
  }
  return 0;
#endif
}

// A TCP connection to the server from `source` (an IPv4 loopback address).
int Connect(int port, const char* source = "127.0.0.2") {
  int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in from{};
  from.sin_family = AF_INET;
  ::inet_pton(AF_INET, source, &from.sin_addr);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<std::uint16_t>(port));
  ::inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0 ||
      ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) {
    ::close(fd);
    return -1;
  }
  timeval tv{10, 0};  // no single read or write of the test blocks longer
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  return fd;
}

// True once the peer has closed `fd` (or reset it); waits at most `bound`.
bool ClosedByPeerWithin(int fd, std::chrono::milliseconds bound) {
  const auto end = Clock::now() + bound;
  char buf[4096];
  while (Clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) return true;
  }
  return false;
}

// A TLS client connection made by hand, for what no well-behaved client sends.
class RawTls {
 public:
  RawTls(int port, const char* source = "127.0.0.2") {
    ctx_ = SSL_CTX_new(TLS_client_method());
    fd_ = Connect(port, source);
    if (fd_ < 0 || !ctx_) return;
    ssl_ = SSL_new(ctx_);
    SSL_set_fd(ssl_, fd_);
    ok_ = SSL_connect(ssl_) == 1;
  }
  ~RawTls() {
    if (ssl_) SSL_free(ssl_);
    if (ctx_) SSL_CTX_free(ctx_);
    if (fd_ >= 0) ::close(fd_);
  }
  RawTls(const RawTls&) = delete;
  RawTls& operator=(const RawTls&) = delete;

  bool ok() const { return ok_; }
  int fd() const { return fd_; }
  bool Write(std::string_view bytes) {
    while (!bytes.empty()) {
      const int n = SSL_write(ssl_, bytes.data(),
                              static_cast<int>(std::min<std::size_t>(bytes.size(), 1 << 16)));
      if (n <= 0) return false;
      bytes.remove_prefix(static_cast<std::size_t>(n));
    }
    return true;
  }
  // Reads until the peer closes, `limit` bytes arrive, or 10 s pass.
  std::string ReadAll(std::size_t limit = 1 << 20) {
    std::string out;
    char buf[4096];
    const auto end = Clock::now() + 10s;
    while (out.size() < limit && Clock::now() < end) {
      const int n = SSL_read(ssl_, buf, sizeof buf);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
    }
    return out;
  }

 private:
  SSL_CTX* ctx_ = nullptr;
  SSL* ssl_ = nullptr;
  int fd_ = -1;
  bool ok_ = false;
};

// How many "HTTP/1.1 NNN" status lines `text` holds, and the first code.
int StatusLines(const std::string& text, int* first = nullptr) {
  int n = 0;
  for (std::size_t at = text.find("HTTP/1.1 "); at != std::string::npos;
       at = text.find("HTTP/1.1 ", at + 1)) {
    if (n++ == 0 && first) *first = std::atoi(text.c_str() + at + 9);
  }
  return n;
}

// The well-behaved client: a health probe every 250 ms from 127.0.0.1,
// recording the slowest answer and any probe that failed.
class Prober {
 public:
  Prober(const TestPki& pki, int port) {
    thread_ = std::thread([this, ca = pki.path("ca.pem"), port] {
      while (!stop_.load()) {
        httplib::SSLClient cli("127.0.0.1", port);
        cli.set_ca_cert_path(ca.c_str());
        cli.enable_server_certificate_verification(true);
        cli.set_connection_timeout(5, 0);
        cli.set_read_timeout(5, 0);
        const auto start = Clock::now();
        auto res = cli.Get("/v2/health/ready");
        const auto took =
            std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start);
        if (!res || res->status != 200) failed_.fetch_add(1);
        if (took.count() > slowest_ms_.load()) slowest_ms_.store(took.count());
        probes_.fetch_add(1);
        std::this_thread::sleep_for(250ms);
      }
    });
  }
  ~Prober() { Stop(); }
  void Stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }
  int probes() const { return probes_.load(); }
  int failed() const { return failed_.load(); }
  long slowest_ms() const { return slowest_ms_.load(); }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<int> probes_{0}, failed_{0};
  std::atomic<long> slowest_ms_{0};
  std::thread thread_;
};

class HostileClients : public ::testing::Test {
 protected:
  TestPki pki;
  void SetUp() override {
    ASSERT_TRUE(pki.ok()) << "openssl could not make the test PKI";
    std::signal(SIGPIPE, SIG_IGN);  // writes to a connection the server cut fail, not kill
  }
  std::unique_ptr<RunningServer> Start(const ServerOptions& o) {
    auto s = Server::Create(o);
    EXPECT_TRUE(s.ok()) << s.status().message();
    if (!s.ok()) return nullptr;
    return std::make_unique<RunningServer>(std::move(s).value());
  }
};

// Defect 1: 32-40 connections dripping a byte at a time, or silent, took
// every connection thread of the old front, for as long as they liked.
TEST_F(HostileClients, SlowAndSilentConnectionsNeitherStallOthersNorStayOpen) {
  ServerOptions o = TestServerOptions(pki);
  o.header_timeout_s = 4;
  o.max_connections_per_address = 64;  // hold all 40: the deadline must cut them
  auto server = Start(o);
  ASSERT_TRUE(server);
  const long held_before = HeldBytes();
  Prober prober(pki, server->port());

  // 15 silent TCP connections, 15 that drip a TLS record header and then a
  // byte every 200 ms, 10 that finish the handshake and drip HTTP headers.
  std::vector<int> silent, dripping;
  for (int i = 0; i < 15; ++i) silent.push_back(Connect(server->port()));
  for (int i = 0; i < 15; ++i) dripping.push_back(Connect(server->port()));
  std::vector<std::unique_ptr<RawTls>> slow_headers;
  for (int i = 0; i < 10; ++i) slow_headers.push_back(std::make_unique<RawTls>(server->port()));
  for (int fd : silent) ASSERT_GE(fd, 0);
  for (int fd : dripping) ASSERT_GE(fd, 0);
  for (auto& t : slow_headers) ASSERT_TRUE(t->ok()) << "TLS handshake of an attacker";
  const auto start = Clock::now();
  const std::string record = std::string("\x16\x03\x01\x40\x00", 5);  // a 16 KiB handshake record
  const std::string request = "POST /v2/models/framescope-oracle/infer HTTP/1.1\r\nHost: x\r\n";
  std::vector<bool> cut(dripping.size() + slow_headers.size(), false);
  long max_held = held_before;
  for (std::size_t step = 0; Clock::now() - start < 12s; ++step) {
    for (std::size_t i = 0; i < dripping.size(); ++i) {
      const char byte = step < record.size() ? record[step] : 'x';
      if (!cut[i] && ::send(dripping[i], &byte, 1, MSG_NOSIGNAL) != 1) cut[i] = true;
    }
    for (std::size_t i = 0; i < slow_headers.size(); ++i) {
      const std::size_t k = dripping.size() + i;
      const std::string byte(1, request[step % request.size()]);
      if (!cut[k] && !slow_headers[i]->Write(byte)) cut[k] = true;
    }
    max_held = std::max(max_held, HeldBytes());
    std::this_thread::sleep_for(200ms);
  }
  // Every attacker, silent or dripping, was cut after its 4 s header deadline.
  for (int fd : silent)
    EXPECT_TRUE(ClosedByPeerWithin(fd, 3s)) << "a silent connection stayed open";
  for (int fd : dripping)
    EXPECT_TRUE(ClosedByPeerWithin(fd, 3s)) << "a dripping connection stayed open";
  for (auto& t : slow_headers)
    EXPECT_TRUE(ClosedByPeerWithin(t->fd(), 3s)) << "slow headers stayed open";
  prober.Stop();
  std::printf(
      "measured: 40 slow or silent connections for 12 s: %d probes, slowest %ld ms, "
      "held memory +%ld bytes\n",
      prober.probes(), prober.slowest_ms(), max_held - held_before);
  EXPECT_GE(prober.probes(), 10);
  EXPECT_EQ(prober.failed(), 0);
  EXPECT_LT(prober.slowest_ms(), 2000) << "a well-behaved client waited";
  EXPECT_LT(max_held - held_before, 64l << 20)
      << "memory grew by " << (max_held - held_before) << " bytes";
  for (int fd : silent) ::close(fd);
  for (int fd : dripping) ::close(fd);
}

// A client with a token that sends its body a byte at a time holds its
// share of the body budget only until the body deadline, and the cut is
// counted where an operator looks.
TEST_F(HostileClients, ABodyDrippedPastItsDeadlineIsCutAndCounted) {
  ServerOptions o = TestServerOptions(pki);
  o.body_timeout_s = 3;
  auto server = Start(o);
  ASSERT_TRUE(server);
  RawTls t(server->port());
  ASSERT_TRUE(t.ok());
  ASSERT_TRUE(
      t.Write("POST /v2/models/framescope-oracle/infer HTTP/1.1\r\nHost: x\r\n"
              "Authorization: Bearer " +
              TestPki::token() + "\r\nContent-Length: 100000\r\n\r\n"));
  const auto start = Clock::now();
  bool cut = false;
  while (!cut && Clock::now() - start < 20s) {
    cut = !t.Write("x") || ClosedByPeerWithin(t.fd(), 200ms);
  }
  const auto took = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start);
  EXPECT_TRUE(cut) << "a dripped body outlived its deadline";
  EXPECT_GE(took.count(), 2500) << "cut before its deadline";
  httplib::SSLClient cli("127.0.0.1", server->port());
  cli.set_ca_cert_path(pki.path("ca.pem").c_str());
  cli.enable_server_certificate_verification(true);
  // The reservation is given back when libmicrohttpd reports the cut
  // request complete, which can come after the client saw the close: wait,
  // bounded.
  std::string body;
  for (const auto end = Clock::now() + 30s; Clock::now() < end;) {
    auto m = cli.Get("/metrics", {{"Authorization", "Bearer " + TestPki::token()}});
    ASSERT_TRUE(m);
    body = m->body;
    if (body.find("framescope_oracle_buffered_bytes 0\n") != std::string::npos) break;
    std::this_thread::sleep_for(50ms);
  }
  EXPECT_NE(body.find("framescope_oracle_connections_cut_total{phase=\"body\"} 1\n"),
            std::string::npos)
      << body;
  EXPECT_NE(body.find("framescope_oracle_buffered_bytes 0\n"), std::string::npos)
      << "the cut request's reservation was not given back";
}

TEST_F(HostileClients, OneAddressGetsAtMostItsShareOfConnections) {
  ServerOptions o = TestServerOptions(pki);
  o.max_connections_per_address = 4;
  auto server = Start(o);
  ASSERT_TRUE(server);
  // Five connections from one address. The server's event-loop threads
  // accept from one listening socket, so which of the five is counted fifth
  // is theirs to decide (on a busy CI machine it was not the last one
  // connected): the contract is that exactly one is closed, four stay.
  std::vector<int> fds;
  for (int i = 0; i < 5; ++i) {
    fds.push_back(Connect(server->port()));
    ASSERT_GE(fds.back(), 0);
  }
  int closed = -1;
  for (const auto end = Clock::now() + 10s; closed < 0 && Clock::now() < end;)
    for (int i = 0; i < 5 && closed < 0; ++i)
      if (ClosedByPeerWithin(fds[i], 20ms)) closed = i;
  EXPECT_GE(closed, 0) << "all five connections from one address were kept";
  for (int i = 0; i < 5; ++i) {
    if (i == closed) continue;
    EXPECT_FALSE(ClosedByPeerWithin(fds[i], 100ms))
        << "connection " << i << " of five was closed too (" << closed << " was)";
  }
  // Another address is not affected.
  Prober prober(pki, server->port());
  while (prober.probes() < 3) std::this_thread::sleep_for(50ms);
  prober.Stop();
  EXPECT_EQ(prober.failed(), 0);
  for (int fd : fds) ::close(fd);
}

// Defect 2: 32 unauthenticated 64 MB bodies raised RSS from 205 MB to 2 GB:
// the token was checked after the body was read.
TEST_F(HostileClients, UnauthenticatedBodiesAreRefusedBeforeAByteOfThemIsRead) {
  ServerOptions o = TestServerOptions(pki);
  auto server = Start(o);
  ASSERT_TRUE(server);
  const long held_before = HeldBytes();
  Prober prober(pki, server->port());
  std::atomic<long> max_held{held_before};
  std::atomic<int> refused{0}, answered{0};
  std::vector<std::thread> attackers;
  const std::string chunk(1 << 20, 'x');
  // For 8 s, 32 attackers over and over: half read the answer to their
  // headers first, half blast the 64 MiB body at once as the review did.
  const auto stop_at = Clock::now() + 8s;
  std::atomic<int> attempts{0};
  for (int i = 0; i < 32; ++i)
    attackers.emplace_back([&, reader = i % 2 == 0] {
      while (Clock::now() < stop_at) {
        RawTls t(server->port());
        if (!t.ok()) continue;
        attempts.fetch_add(1);
        t.Write("POST /v2/models/framescope-oracle/infer HTTP/1.1\r\nHost: x\r\nContent-Length: " +
                std::to_string(o.max_body_bytes) + "\r\n\r\n");
        if (reader) {
          // The answer comes without a byte of the body, and the connection closes.
          int status = 0;
          const std::string reply = t.ReadAll();
          if (StatusLines(reply, &status) == 1) answered.fetch_add(1);
          if (status == 401) refused.fetch_add(1);
        }
        // Blast the body: nobody reads it, so no memory holds it.
        for (int mb = 0; mb < 64 && t.Write(chunk); ++mb) {
        }
      }
    });
  std::thread sampler([&] {
    while (Clock::now() < stop_at + 1s) {
      const long now_held = HeldBytes();
      if (now_held > max_held.load()) max_held.store(now_held);
      std::this_thread::sleep_for(20ms);
    }
  });
  for (auto& a : attackers) a.join();
  sampler.join();
  prober.Stop();
  std::printf(
      "measured: 32 attackers sending unauthenticated 64 MiB bodies for 8 s (%d connections): "
      "%d probes, slowest %ld ms, held memory +%ld bytes\n",
      attempts.load(), prober.probes(), prober.slowest_ms(), max_held.load() - held_before);
  EXPECT_GE(prober.probes(), 10);
  EXPECT_EQ(prober.failed(), 0);
  EXPECT_LT(prober.slowest_ms(), 2000) << "a well-behaved client waited";
  EXPECT_LT(max_held.load() - held_before, 64l << 20)
      << "memory grew by " << (max_held.load() - held_before) << " bytes";
  EXPECT_GE(answered.load(), 16);
  EXPECT_EQ(refused.load(), answered.load()) << "an answer other than 401";
}

TEST_F(HostileClients, AuthenticatedBodiesShareABoundedBuffer) {
  ServerOptions o = TestServerOptions(pki);
  o.max_body_bytes = 4u << 20;
  o.max_buffered_bytes = 8u << 20;
  o.retry_after_s = 3;
  auto server = Start(o);
  ASSERT_TRUE(server);
  const std::string headers =
      "POST /v2/models/framescope-oracle/infer HTTP/1.1\r\nHost: x\r\n"
      "Authorization: Bearer " +
      TestPki::token() + "\r\nContent-Length: " + std::to_string(4u << 20) + "\r\n\r\n";
  RawTls first(server->port()), second(server->port()), third(server->port());
  ASSERT_TRUE(first.ok() && second.ok() && third.ok());
  ASSERT_TRUE(first.Write(headers));
  ASSERT_TRUE(second.Write(headers));
  // The first two hold the whole budget while their bodies come; the third
  // is told to come back, and no byte of its body is read.
  ASSERT_TRUE(first.Write(std::string(1000, 'x')));
  // Wait (bounded) until the server holds both reservations.
  httplib::SSLClient cli("127.0.0.1", server->port());
  cli.set_ca_cert_path(pki.path("ca.pem").c_str());
  cli.enable_server_certificate_verification(true);
  const std::string full = "framescope_oracle_buffered_bytes " + std::to_string(8u << 20) + "\n";
  bool held = false;
  for (const auto end = Clock::now() + 30s; !held && Clock::now() < end;) {
    auto m = cli.Get("/metrics", {{"Authorization", "Bearer " + TestPki::token()}});
    held = m && m->body.find(full) != std::string::npos;
    if (!held) std::this_thread::sleep_for(50ms);
  }
  ASSERT_TRUE(held) << "the server never held both bodies' reservations";
  ASSERT_TRUE(third.Write(headers));
  const std::string reply = third.ReadAll(4096);
  int status = 0;
  ASSERT_EQ(StatusLines(reply, &status), 1) << reply;
  EXPECT_EQ(status, 503) << reply;
  EXPECT_NE(reply.find("Retry-After: 3"), std::string::npos) << reply;
  EXPECT_NE(reply.find("bodies"), std::string::npos) << reply;
}

// Defect 2, headers: 12,000 headers of 8 KB were accepted on an
// unauthenticated GET. Now at most 32 KiB of them (431, then closed; the
// answer itself is checked below, where no write can race the close).
TEST_F(HostileClients, AHeaderFloodGetsOneAnswerAndTheConnectionCloses) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  const long held_before = HeldBytes();
  RawTls t(server->port());
  ASSERT_TRUE(t.ok());
  std::string header = "X-Flood: " + std::string(8000, 'a') + "\r\n";
  std::size_t sent = 0;
  bool wrote = t.Write("GET /v2 HTTP/1.1\r\nHost: x\r\n");
  for (int i = 0; wrote && i < 12000; ++i) {
    pollfd p{t.fd(), POLLIN, 0};
    if (::poll(&p, 1, 0) > 0) break;  // the server answered (or closed): stop sending
    wrote = t.Write(header);
    if (wrote) sent += header.size();
  }
  // What was sent sits in the kernel's socket buffers (a few MiB on
  // loopback), not in the server: its memory is the measure.
  EXPECT_LT(sent, 16u << 20) << "the server kept reading headers";
  EXPECT_TRUE(ClosedByPeerWithin(t.fd(), 5s)) << "the connection stayed open";
  EXPECT_LT(HeldBytes() - held_before, 8l << 20);
}

TEST_F(HostileClients, TooManyHeaderLinesAnOverlongLineAndAmbiguousLengthsAreRefusedOnce) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  const std::string auth = "Authorization: Bearer " + TestPki::token() + "\r\n";
  const std::string infer = "POST /v2/models/framescope-oracle/infer HTTP/1.1\r\nHost: x\r\n";
  struct Case {
    const char* what;
    std::string request;
    int status;
    const char* says;
  };
  std::string many;
  for (int i = 0; i < 100; ++i) many += "X-" + std::to_string(i) + ": 1\r\n";
  const std::vector<Case> cases = {
      {"100 header lines", "GET /v2 HTTP/1.1\r\nHost: x\r\n" + auth + many + "\r\n", 431,
       "too many header lines"},
      {"two Content-Length", infer + auth + "Content-Length: 2\r\nContent-Length: 40\r\n\r\n{}",
       400, "more than one Content-Length"},
      {"Content-Length and Transfer-Encoding",
       infer + auth + "Content-Length: 2\r\nTransfer-Encoding: chunked\r\n\r\n2\r\n{}\r\n0\r\n\r\n",
       400, "Transfer-Encoding"},
      {"one 40 KB header line",
       "GET /v2 HTTP/1.1\r\nHost: x\r\nX-Long: " + std::string(40000, 'a') + "\r\n\r\n", 431,
       nullptr},
  };
  for (const Case& c : cases) {
    RawTls t(server->port());
    ASSERT_TRUE(t.ok()) << c.what;
    t.Write(c.request);
    const std::string reply = t.ReadAll();
    int status = 0;
    EXPECT_EQ(StatusLines(reply, &status), 1) << c.what << ": " << reply.substr(0, 400);
    EXPECT_EQ(status, c.status) << c.what << ": " << reply.substr(0, 400);
    if (c.says) {
      EXPECT_NE(reply.find(c.says), std::string::npos) << c.what << ": " << reply;
    }
  }
}

// The unknown-model 404 named the served model to callers without a token.
TEST_F(HostileClients, NothingAboutTheServerIsToldBeforeTheToken) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  RawTls t(server->port());
  ASSERT_TRUE(t.ok());
  t.Write("GET /v2/models/guess HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string reply = t.ReadAll();
  int status = 0;
  EXPECT_EQ(StatusLines(reply, &status), 1);
  EXPECT_EQ(status, 401) << reply;
  EXPECT_EQ(reply.find("framescope-oracle"), std::string::npos) << reply;
}

}  // namespace
