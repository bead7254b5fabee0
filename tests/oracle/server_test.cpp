// framescope-oracle's server over real TLS on loopback: the contract of
// docs/oracle-protocol.md, every limit with its status, and the client's
// refusals of bad certificates and host names.
#include "framescope/oracle/server.h"

#include <gtest/gtest.h>
#include <httplib.h>

#include <atomic>
#include <future>
#include <mutex>

#include "framescope/oracle/client.h"
#include "oracle_support.h"

namespace {

using framescope::Code;
using framescope::testing::RunningServer;
using framescope::testing::TestPki;
using framescope::testing::TestServerOptions;
using framescope::testing::VtestJpegs;
using namespace framescope::oracle;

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

}  // namespace
