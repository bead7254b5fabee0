// framescope-oracle's server over real TLS on loopback: the contract of
// docs/oracle-protocol.md, every limit with its status, and the client's
// refusals of bad certificates and host names.
#include "framescope/oracle/server.h"

#include <gtest/gtest.h>
#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <future>
#include <mutex>
#include <thread>

#include "framescope/oracle/client.h"
#include "oracle_support.h"

namespace {

using framescope::Code;
using framescope::testing::RunningServer;
using framescope::testing::TestPki;
using framescope::testing::TestServerOptions;
using framescope::testing::VtestJpegs;
using namespace framescope::oracle;

// The request log (and the per-vehicle metrics, updated just before it) is
// written when libmicrohttpd reports the request complete, which can come
// after the client has read its answer: wait, bounded, for `lines` lines.
std::string LogWithLines(std::mutex& mu, const std::string& log, std::size_t lines) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  for (;;) {
    {
      std::lock_guard lock(mu);
      if (static_cast<std::size_t>(std::count(log.begin(), log.end(), '\n')) >= lines ||
          std::chrono::steady_clock::now() > end)
        return log;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

std::unique_ptr<RunningServer> Start(const ServerOptions& o) {
  auto s = Server::Create(o);
  EXPECT_TRUE(s.ok()) << s.status().message();
  if (!s.ok()) return nullptr;
  return std::make_unique<RunningServer>(std::move(s).value());
}

ClientOptions ClientFor(const TestPki& pki, const RunningServer& server) {
  ClientOptions c;
  c.url = server.url();
  c.ca_file = pki.path("ca.pem");
  c.token = TestPki::token();
  c.timeout_ms = 60000;
  return c;
}

std::unique_ptr<Client> MakeClient(const ClientOptions& c) {
  auto client = Client::Create(c);
  EXPECT_TRUE(client.ok()) << client.status().message();
  return client.ok() ? std::move(client).value() : nullptr;
}

std::vector<std::span<const std::uint8_t>> Spans(const std::vector<std::vector<std::uint8_t>>& v) {
  return {v.begin(), v.end()};
}

// A raw HTTPS client for what our Client never sends.
httplib::Result RawPost(const TestPki& pki, int port, const std::string& body,
                        httplib::Headers headers,
                        const std::string& path = "/v2/models/framescope-oracle/infer") {
  httplib::SSLClient cli("127.0.0.1", port);
  cli.set_ca_cert_path(pki.path("ca.pem").c_str());
  cli.enable_server_certificate_verification(true);
  cli.set_read_timeout(60, 0);
  return cli.Post(path.c_str(), headers, body, "application/json");
}

class ServerTest : public ::testing::Test {
 protected:
  TestPki pki;
  void SetUp() override { ASSERT_TRUE(pki.ok()) << "openssl could not make the test PKI"; }
};

TEST_F(ServerTest, LabelsABatchAndFailsOnlyTheBadImage) {
  ServerOptions o = TestServerOptions(pki);
  std::mutex log_mu;
  std::vector<std::string> lines;
  o.log = [&](std::string_view line) {
    std::lock_guard lock(log_mu);
    lines.emplace_back(line);
  };
  auto server = Start(o);
  ASSERT_TRUE(server);
  auto client = MakeClient(ClientFor(pki, *server));
  ASSERT_TRUE(client);
  auto jpegs = VtestJpegs(3);
  jpegs.insert(jpegs.begin() + 1, std::vector<std::uint8_t>{'n', 'o', 't', 'j', 'p', 'g'});
  Reply r = client->Infer(Spans(jpegs));
  ASSERT_TRUE(r.status.ok()) << r.status.message();
  EXPECT_EQ(r.http_status, 200);
  EXPECT_EQ(r.response.model_version, server->server().model_version());
  ASSERT_EQ(r.response.errors.size(), 4u);
  EXPECT_EQ(r.response.errors[0], "");
  EXPECT_NE(r.response.errors[1].find("not a JPEG"), std::string::npos);
  EXPECT_EQ(r.response.errors[2], "");
  int people[4] = {};
  for (const Detection& d : r.response.detections) {
    ASSERT_GE(d.image, 0);
    ASSERT_LT(d.image, 4);
    people[d.image] += d.class_id == 0 && d.score >= 0.4f;
  }
  EXPECT_EQ(people[1], 0);
  for (int i : {0, 2, 3}) EXPECT_GE(people[i], 2) << "image " << i;
  // Wire bytes are measured: at least the JPEGs went up.
  std::int64_t jpeg_bytes = 0;
  for (const auto& j : jpegs) jpeg_bytes += static_cast<std::int64_t>(j.size());
  EXPECT_GT(r.bytes_up, jpeg_bytes);
  EXPECT_LT(r.bytes_up, jpeg_bytes + 2048);  // JSON header, HTTP headers, 4 bytes per image
  EXPECT_GT(r.bytes_down, 0);
  // One log line for the request, with its status, batch size and latency.
  server.reset();
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].rfind("POST /v2/models/framescope-oracle/infer 200 images=4 detections=", 0),
            0u)
      << lines[0];
  EXPECT_NE(lines[0].find(" latency_ms="), std::string::npos) << lines[0];
  EXPECT_EQ(lines[0].find("latency_ms=-"), std::string::npos) << lines[0];
}

TEST_F(ServerTest, AcceptsTheAllJsonBase64FormAndAnswersInJson) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  auto jpegs = VtestJpegs(1);
  std::string body = EncodeInferRequestBase64(Spans(jpegs), "curl-1");
  auto res = RawPost(pki, server->port(), body, {{"Authorization", "Bearer " + TestPki::token()}});
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200) << res->body;
  EXPECT_FALSE(res->has_header(std::string(kHeaderLengthField)));
  auto parsed = ParseInferResponse(res->body, std::nullopt, 1);
  ASSERT_TRUE(parsed.ok()) << parsed.status().message();
  EXPECT_EQ(parsed->id, "curl-1");
  EXPECT_FALSE(parsed->detections.empty());
}

TEST_F(ServerTest, RefusesMissingAndWrongTokens) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  auto jpegs = VtestJpegs(1);
  for (const std::string& token : {std::string(), std::string("wrong-token")}) {
    ClientOptions c = ClientFor(pki, *server);
    c.token = token;
    auto client = MakeClient(c);
    Reply r = client->Infer(Spans(jpegs));
    EXPECT_EQ(r.http_status, 401);
    EXPECT_EQ(r.status.code(), Code::kPermissionDenied) << r.status.message();
    // The health probe needs no token.
    EXPECT_TRUE(client->Ready().status.ok());
  }
}

// A refusal decided at the headers reaches the client as its status, not
// as a reset connection: small bodies are read and dropped first, big ones
// never leave the client (Expect: 100-continue). The uplink needs the
// status: 413 halves its batch, 401 is logged as a credentials problem.
TEST_F(ServerTest, ARefusedBatchIsAnsweredNotReset) {
  ServerOptions o = TestServerOptions(pki);
  o.max_body_bytes = 200000;
  auto server = Start(o);
  ASSERT_TRUE(server);
  ClientOptions c = ClientFor(pki, *server);
  c.token = "wrong";
  auto wrong = MakeClient(c);
  auto right = MakeClient(ClientFor(pki, *server));
  const std::vector<std::vector<std::uint8_t>> small{std::vector<std::uint8_t>(150000, 0xFF)};
  const std::vector<std::vector<std::uint8_t>> medium{std::vector<std::uint8_t>(600000, 0xFF)};
  const std::vector<std::vector<std::uint8_t>> big{std::vector<std::uint8_t>(3000000, 0xFF)};
  for (int i = 0; i < 8; ++i) {
    Reply r = wrong->Infer(Spans(small));
    EXPECT_EQ(r.http_status, 401) << "round " << i << ": " << r.status.message();
    r = right->Infer(Spans(medium));
    EXPECT_EQ(r.http_status, 413) << "round " << i << ": " << r.status.message();
    r = right->Infer(Spans(big));
    EXPECT_EQ(r.http_status, 413) << "round " << i << ": " << r.status.message();
    EXPECT_LT(r.bytes_up, 1000000) << "a refused big batch was sent anyway";
  }
}

TEST_F(ServerTest, MalformedRequestsGet400WithAMessage) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  httplib::Headers auth{{"Authorization", "Bearer " + TestPki::token()}};
  auto res = RawPost(pki, server->port(), "{\"inputs\": [", auth);
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 400);
  EXPECT_NE(ErrorMessageOf(res->body).find("not valid JSON"), std::string::npos) << res->body;
  httplib::Headers bad_length = auth;
  bad_length.emplace(std::string(kHeaderLengthField), "99999");
  res = RawPost(pki, server->port(), "{}", bad_length);
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 400);
  EXPECT_NE(res->body.find("longer than the body"), std::string::npos) << res->body;
  res = RawPost(pki, server->port(), "{}", auth, "/v2/models/other/infer");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 404);
  EXPECT_NE(res->body.find("unknown model 'other'"), std::string::npos) << res->body;
}

TEST_F(ServerTest, LimitsGet413) {
  ServerOptions o = TestServerOptions(pki);
  o.limits.max_images = 2;
  o.max_body_bytes = 200000;
  auto server = Start(o);
  ASSERT_TRUE(server);
  auto client = MakeClient(ClientFor(pki, *server));
  std::vector<std::vector<std::uint8_t>> three(3, std::vector<std::uint8_t>(100, 0xFF));
  Reply r = client->Infer(Spans(three));
  EXPECT_EQ(r.http_status, 413);
  EXPECT_EQ(r.status.code(), Code::kTooLarge);
  EXPECT_NE(r.status.message().find("at most 2 images"), std::string::npos) << r.status.message();
  std::vector<std::vector<std::uint8_t>> big{std::vector<std::uint8_t>(300000, 0xFF)};
  r = client->Infer(Spans(big));
  EXPECT_EQ(r.http_status, 413);
  EXPECT_EQ(r.status.code(), Code::kTooLarge) << r.status.message();
}

TEST_F(ServerTest, AFullQueueGets503WithRetryAfter) {
  ServerOptions o = TestServerOptions(pki);
  o.workers = 1;
  o.queue_depth = 1;
  o.retry_after_s = 7;
  auto server = Start(o);
  ASSERT_TRUE(server);
  auto jpegs = VtestJpegs(4);
  // Six clients at once, each with a batch that takes the worker about a
  // second: one runs, one waits, the rest find the queue full.
  std::vector<std::future<Reply>> replies;
  for (int i = 0; i < 6; ++i)
    replies.push_back(std::async(std::launch::async, [&] {
      auto client = MakeClient(ClientFor(pki, *server));
      return client->Infer(Spans(jpegs));
    }));
  int ok = 0, busy = 0;
  for (auto& f : replies) {
    Reply r = f.get();
    if (r.http_status == 200) ++ok;
    if (r.http_status == 503) {
      ++busy;
      EXPECT_EQ(r.status.code(), Code::kUnavailable);
      ASSERT_TRUE(r.retry_after_s.has_value());
      EXPECT_EQ(*r.retry_after_s, 7);
    }
  }
  EXPECT_EQ(ok + busy, 6);
  EXPECT_GE(ok, 1);
  EXPECT_GE(busy, 1);
}

TEST_F(ServerTest, MetadataAndHealth) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  httplib::SSLClient cli("127.0.0.1", server->port());
  cli.set_ca_cert_path(pki.path("ca.pem").c_str());
  cli.enable_server_certificate_verification(true);
  auto live = cli.Get("/v2/health/live");
  ASSERT_TRUE(live);
  EXPECT_EQ(live->status, 200);
  auto meta = cli.Get("/v2/models/framescope-oracle");
  ASSERT_TRUE(meta);
  EXPECT_EQ(meta->status, 401);
  meta = cli.Get("/v2/models/framescope-oracle", {{"Authorization", "Bearer " + TestPki::token()}});
  ASSERT_TRUE(meta);
  EXPECT_EQ(meta->status, 200);
  EXPECT_NE(meta->body.find("\"IMAGES\""), std::string::npos);
  EXPECT_NE(meta->body.find(server->server().model_version()), std::string::npos);
}

TEST_F(ServerTest, TheClientRefusesAnUntrustedCertificateAndSaysWhy) {
  auto server = Start(TestServerOptions(pki));
  ASSERT_TRUE(server);
  ClientOptions c = ClientFor(pki, *server);
  c.ca_file = pki.path("other-ca.pem");
  auto client = MakeClient(c);
  auto jpegs = VtestJpegs(1);
  Reply r = client->Infer(Spans(jpegs));
  EXPECT_EQ(r.http_status, 0);
  EXPECT_EQ(r.status.code(), Code::kPermissionDenied);
  EXPECT_NE(r.status.message().find("TLS refused"), std::string::npos) << r.status.message();
  EXPECT_NE(r.status.message().find("certificate"), std::string::npos) << r.status.message();
  EXPECT_EQ(r.status.message().find(TestPki::token()), std::string::npos);
}

TEST_F(ServerTest, TheClientRefusesAWrongHostNameUnlessInsecure) {
  ServerOptions o = TestServerOptions(pki);
  o.cert_file = pki.path("noip.pem");  // for "localhost" only
  o.key_file = pki.path("noip.key");
  auto server = Start(o);
  ASSERT_TRUE(server);
  auto jpegs = VtestJpegs(1);
  ClientOptions c = ClientFor(pki, *server);  // https://127.0.0.1:port
  Reply r = MakeClient(c)->Infer(Spans(jpegs));
  EXPECT_EQ(r.status.code(), Code::kPermissionDenied);
  EXPECT_NE(r.status.message().find("127.0.0.1"), std::string::npos) << r.status.message();
  c.url = "https://localhost:" + std::to_string(server->port());
  EXPECT_TRUE(MakeClient(c)->Infer(Spans(jpegs)).status.ok());
  c.url = server->url();
  c.insecure = true;
  c.ca_file = pki.path("other-ca.pem");
  r = MakeClient(c)->Infer(Spans(jpegs));
  EXPECT_TRUE(r.status.ok()) << r.status.message();
}

TEST_F(ServerTest, MutualTlsNeedsAClientCertificate) {
  ServerOptions o = TestServerOptions(pki);
  o.client_ca_file = pki.path("ca.pem");
  auto server = Start(o);
  ASSERT_TRUE(server);
  auto jpegs = VtestJpegs(1);
  ClientOptions c = ClientFor(pki, *server);
  Reply r = MakeClient(c)->Infer(Spans(jpegs));
  EXPECT_FALSE(r.status.ok());
  EXPECT_EQ(r.http_status, 0) << "no HTTP exchange without a client certificate";
  c.client_cert_file = pki.path("client.pem");
  c.client_key_file = pki.path("client.key");
  r = MakeClient(c)->Infer(Spans(jpegs));
  EXPECT_TRUE(r.status.ok()) << r.status.message();
}

TEST_F(ServerTest, StartUpErrorsNameTheFile) {
  ServerOptions o = TestServerOptions(pki);
  o.cert_file = "/nonexistent/cert.pem";
  auto s = Server::Create(o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("/nonexistent/cert.pem"), std::string::npos);
  o = TestServerOptions(pki);
  o.key_file = pki.path("ca.pem");  // not the certificate's key
  s = Server::Create(o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("not a usable certificate and key"), std::string::npos);
  o = TestServerOptions(pki);
  o.token.clear();
  EXPECT_FALSE(Server::Create(o).ok());
}

// A fleet: one token per vehicle, and one for the Prometheus scraper.
class FleetServerTest : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    tokens_ = pki.path("tokens.txt");
    WriteTokens("# vehicle token\ncar-7 " + TestPki::token() + "\ncar-8 token-of-car-8\n" +
                "prometheus token-of-the-scraper\n");
    ServerOptions o = TestServerOptions(pki);
    o.token.clear();
    o.tokens_file = tokens_;
    o.log = [this](std::string_view line) {
      std::lock_guard lock(log_mu_);
      log_ += std::string(line) + "\n";
    };
    server_ = Start(o);
    ASSERT_TRUE(server_);
  }
  void WriteTokens(const std::string& text) { std::ofstream(tokens_) << text; }
  // The log once it has `lines` lines (LogWithLines).
  std::string Log(std::size_t lines) { return LogWithLines(log_mu_, log_, lines); }
  Reply InferAs(const std::string& token, const std::string& vehicle, const std::string& camera,
                const std::vector<std::vector<std::uint8_t>>& jpegs) {
    ClientOptions c = ClientFor(pki, *server_);
    c.token = token;
    c.from = {vehicle, camera};
    return MakeClient(c)->Infer(Spans(jpegs));
  }
  httplib::Result Get(const std::string& path, const std::string& token) {
    httplib::SSLClient cli("127.0.0.1", server_->port());
    cli.set_ca_cert_path(pki.path("ca.pem").c_str());
    cli.enable_server_certificate_verification(true);
    cli.set_read_timeout(60, 0);
    return cli.Get(path.c_str(), {{"Authorization", "Bearer " + token}});
  }

  std::string tokens_;
  std::mutex log_mu_;
  std::string log_;
  std::unique_ptr<RunningServer> server_;
};

TEST_F(FleetServerTest, EachVehicleIsNamedByItsTokenInTheLogAndTheMetrics) {
  auto jpegs = VtestJpegs(2);
  Reply r = InferAs(TestPki::token(), "car-7", "front", jpegs);
  ASSERT_TRUE(r.status.ok()) << r.status.message();
  EXPECT_EQ(r.response.id, "car-7-1") << "the request's id names the vehicle and counts";
  // A token that belongs to another vehicle than the request names: 403.
  r = InferAs("token-of-car-8", "car-7", "front", jpegs);
  EXPECT_EQ(r.http_status, 403);
  EXPECT_NE(r.status.message().find("the bearer token is 'car-8''s, the request names vehicle "
                                    "'car-7'"),
            std::string::npos)
      << r.status.message();
  // Naming no vehicle, the token's is used.
  r = InferAs("token-of-car-8", "", "", {jpegs[0]});
  ASSERT_TRUE(r.status.ok()) << r.status.message();
  const std::string log = Log(3);
  EXPECT_NE(log.find("POST /v2/models/framescope-oracle/infer 200 images=2"), std::string::npos);
  EXPECT_NE(log.find("vehicle=car-7 camera=front"), std::string::npos) << log;
  EXPECT_NE(log.find("403 images=0 detections=0"), std::string::npos) << log;
  EXPECT_NE(log.find("vehicle=car-8 camera=-"), std::string::npos) << log;
  EXPECT_EQ(log.find(TestPki::token()), std::string::npos) << "a token must never be logged";

  auto metrics = Get("/metrics", "token-of-the-scraper");
  ASSERT_TRUE(metrics);
  ASSERT_EQ(metrics->status, 200) << metrics->body;
  const std::string& m = metrics->body;
  EXPECT_NE(m.find("framescope_oracle_requests_total{vehicle=\"car-7\",code=\"200\"} 1"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("framescope_oracle_requests_total{vehicle=\"car-8\",code=\"403\"} 1"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("framescope_oracle_images_total{vehicle=\"car-7\"} 2"), std::string::npos) << m;
  EXPECT_NE(m.find("framescope_oracle_images_total{vehicle=\"car-8\"} 1"), std::string::npos) << m;
  EXPECT_NE(m.find("framescope_oracle_infer_duration_seconds_count{vehicle=\"car-7\"} 1"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("framescope_oracle_clients 3"), std::string::npos) << m;
  EXPECT_NE(m.find("model_version=\"" + server_->server().model_version() + "\"} 1"),
            std::string::npos)
      << m;
  // Prometheus' own linter passes it (Debian's prometheus package).
  const std::string file = pki.path("oracle.prom"), lint = pki.path("promtool.out");
  std::ofstream(file) << m;
  const int rc = std::system(("promtool check metrics <" + file + " >" + lint + " 2>&1").c_str());
  ASSERT_NE(WEXITSTATUS(rc), 127) << "promtool is missing: tools/dev test installs Debian's "
                                     "prometheus package";
  std::ifstream in(lint);
  const std::string problems{std::istreambuf_iterator<char>(in), {}};
  EXPECT_EQ(WEXITSTATUS(rc), 0) << problems << m;
  // Metrics need a token too.
  auto anonymous = Get("/metrics", "not-a-token");
  ASSERT_TRUE(anonymous);
  EXPECT_EQ(anonymous->status, 401);
}

TEST_F(FleetServerTest, ServerMetadataNeedsAToken) {
  auto meta = Get("/v2", "token-of-car-8");
  ASSERT_TRUE(meta);
  EXPECT_EQ(meta->status, 200);
  EXPECT_NE(meta->body.find("\"name\":\"framescope-oracle\""), std::string::npos) << meta->body;
  EXPECT_NE(meta->body.find("\"version\":\"" + std::string(FRAMESCOPE_VERSION) + "\""),
            std::string::npos)
      << meta->body;
  EXPECT_EQ(Get("/v2", "nope")->status, 401);
  // An unknown model is not named to a caller without a token.
  auto unknown = Get("/v2/models/other", "nope");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 401);
  EXPECT_EQ(unknown->body.find("framescope-oracle"), std::string::npos) << unknown->body;
}

TEST_F(FleetServerTest, ReloadingTheTokensAddsAndRemovesVehiclesAndKeepsThemOnAnError) {
  auto jpegs = VtestJpegs(1);
  WriteTokens("car-7 " + TestPki::token() + "\ncar-9 token-of-car-9\n");
  auto n = server_->server().ReloadTokens();
  ASSERT_TRUE(n.ok()) << n.status().message();
  EXPECT_EQ(*n, 2u);
  EXPECT_TRUE(InferAs("token-of-car-9", "car-9", "", jpegs).status.ok());
  EXPECT_EQ(InferAs("token-of-car-8", "car-8", "", jpegs).http_status, 401);
  // A broken file is refused, naming the line; the tokens stay as they were.
  WriteTokens("car-7 " + TestPki::token() + "\ncar-9 token-of-car-9\ncar-7 again\n");
  n = server_->server().ReloadTokens();
  ASSERT_FALSE(n.ok());
  EXPECT_NE(n.status().message().find(tokens_ + ":3: 'car-7' is listed twice (also at " + tokens_ +
                                      ":1)"),
            std::string::npos)
      << n.status().message();
  EXPECT_TRUE(InferAs("token-of-car-9", "car-9", "", jpegs).status.ok());
}

TEST_F(ServerTest, WithTheSharedTokenTheRequestNamesTheVehicle) {
  ServerOptions o = TestServerOptions(pki);
  std::mutex log_mu;
  std::string log;
  o.log = [&](std::string_view line) {
    std::lock_guard lock(log_mu);
    log += std::string(line) + "\n";
  };
  auto server = Start(o);
  ASSERT_TRUE(server);
  ClientOptions c = ClientFor(pki, *server);
  c.from = {"bus-12", "rear"};
  Reply r = MakeClient(c)->Infer(Spans(VtestJpegs(1)));
  ASSERT_TRUE(r.status.ok()) << r.status.message();
  const std::string logged = LogWithLines(log_mu, log, 1);
  EXPECT_NE(logged.find("vehicle=bus-12 camera=rear"), std::string::npos) << logged;
}

}  // namespace
