// The control socket's protocol: requests round-trip, every malformed one
// gets the right error code, responses carry the daemon's error to the client.
#include "framescope/ipc/control_protocol.h"

#include <gtest/gtest.h>

namespace framescope::ipc {
namespace {

TEST(ControlProtocol, RequestsRoundTrip) {
  std::string line = EncodeControlRequest("select-now", {{"n", 2}});
  ASSERT_EQ(line.back(), '\n');
  line.pop_back();
  ControlRequest r;
  ControlError e;
  ASSERT_TRUE(ParseControlRequest(line, r, e)) << e.message;
  EXPECT_EQ(r.command, "select-now");
  EXPECT_EQ(r.args["n"], 2);
  ASSERT_TRUE(ParseControlRequest(R"({"v":1,"cmd":"status"})", r, e));
  EXPECT_TRUE(r.args.is_object());
  EXPECT_TRUE(r.args.empty());
}

TEST(ControlProtocol, MalformedRequestsGetTheirErrorCode) {
  struct Case {
    std::string line;
    const char* code;
    const char* message;
  } cases[] = {
      {"", "bad_request", "one JSON object"},
      {"status", "bad_request", "one JSON object"},
      {"[1]", "bad_request", "one JSON object"},
      {R"({"cmd":"status"})", "bad_request", "\"v\""},
      {R"({"v":"1","cmd":"status"})", "bad_request", "\"v\""},
      {R"({"v":2,"cmd":"status"})", "version", "speaks 1"},
      {R"({"v":1})", "bad_request", "\"cmd\""},
      {R"({"v":1,"cmd":""})", "bad_request", "\"cmd\""},
      {R"({"v":1,"cmd":"status","args":[]})", "bad_request", "\"args\""},
      {std::string(100, '['), "bad_request", "nested deeper"},
      {std::string(kMaxRequestBytes, ' '), "bad_request", "longer than"},
  };
  for (const Case& c : cases) {
    ControlRequest r;
    ControlError e;
    EXPECT_FALSE(ParseControlRequest(c.line, r, e)) << c.line.substr(0, 40);
    EXPECT_EQ(e.code, c.code) << c.line.substr(0, 40);
    EXPECT_NE(e.message.find(c.message), std::string::npos) << e.message;
  }
}

TEST(ControlProtocol, ResponsesCarryResultsAndErrors) {
  std::string ok = EncodeControlOk({{"paused", true}});
  ok.pop_back();
  auto r = ParseControlResponse(ok);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ((*r)["paused"], true);
  std::string err = EncodeControlError({"unavailable", "no oracle configured"});
  err.pop_back();
  auto e = ParseControlResponse(err);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), Code::kUnavailable);
  EXPECT_EQ(e.status().message(), "unavailable: no oracle configured");
  auto f = ParseControlResponse(EncodeControlError({"failed", "x"}));
  EXPECT_EQ(f.status().code(), Code::kInvalidArgument);
  EXPECT_FALSE(ParseControlResponse("not json").ok());
}

}  // namespace
}  // namespace framescope::ipc
