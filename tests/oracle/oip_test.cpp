// The OIP codec: what the vehicle sends is what the server reads, both
// encodings, and every malformed message is refused with the field named.
#include "framescope/oracle/oip.h"

#include <gtest/gtest.h>

#include <cstring>

#include "alloc_counter.h"

namespace {

using namespace framescope;
using namespace framescope::oracle;

std::vector<std::uint8_t> Bytes(const std::string& s) {
  return {s.begin(), s.end()};
}

std::string Str(std::span<const std::uint8_t> b) {
  return std::string(reinterpret_cast<const char*>(b.data()), b.size());
}

TEST(Oip, BinaryRequestRoundTrips) {
  auto a = Bytes("\xFF\xD8 first image \xFF\xD9"), b = Bytes(""),
       c = Bytes(std::string(70000, 'x'));
  std::vector<std::span<const std::uint8_t>> images{a, b, c};
  Encoded e = EncodeInferRequest(images, true, "req-7");
  ASSERT_TRUE(e.header_length.has_value());
  std::string hl = std::to_string(*e.header_length);
  auto r = ParseInferRequest(e.body, hl, {});
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->id, "req-7");
  EXPECT_TRUE(r->binary_output);
  ASSERT_EQ(r->images.size(), 3u);
  EXPECT_EQ(Str(r->images[0]), Str(a));
  EXPECT_EQ(r->images[1].size(), 0u);
  EXPECT_EQ(Str(r->images[2]), Str(c));
  // The binary part is exactly the 4-byte-length framing after the header.
  EXPECT_EQ(e.body.size(), *e.header_length + 3 * 4 + a.size() + c.size());
}

TEST(Oip, TheSendersIdentityRoundTripsAndABadOneIsRefused) {
  auto a = Bytes("\xFF\xD8 image \xFF\xD9");
  std::vector<std::span<const std::uint8_t>> images{a};
  Encoded e = EncodeInferRequest(images, true, "car-7-1", {"car-7", "front"});
  auto r = ParseInferRequest(e.body, std::to_string(*e.header_length), {});
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->from.vehicle_id, "car-7");
  EXPECT_EQ(r->from.camera, "front");
  // Without an identity the request has no parameters at all, as before.
  e = EncodeInferRequest(images, true, "");
  EXPECT_EQ(e.body.find("\"parameters\":{\"vehicle_id\""), std::string::npos);
  r = ParseInferRequest(e.body, std::to_string(*e.header_length), {});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->from.vehicle_id, "");
  const std::string bad_id =
      R"({"parameters":{"vehicle_id":"car 7"},"inputs":[{"name":"IMAGES","datatype":"BYTES",)"
      R"("shape":[0],"parameters":{"content_type":"base64"},"data":[]}]})";
  r = ParseInferRequest(bad_id, std::nullopt, {});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message().find("request: parameters.vehicle_id must be 1-64 characters"), 0u)
      << r.status().message();
  const std::string not_string =
      R"({"parameters":{"camera":7},"inputs":[{"name":"IMAGES","datatype":"BYTES",)"
      R"("shape":[0],"parameters":{"content_type":"base64"},"data":[]}]})";
  r = ParseInferRequest(not_string, std::nullopt, {});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "request: parameters.camera: must be a string");
}

TEST(Oip, Base64RequestRoundTrips) {
  auto a = Bytes(std::string("\x00\x01\xFE\xFF", 4)), b = Bytes("hello world");
  std::vector<std::span<const std::uint8_t>> images{a, b};
  std::string body = EncodeInferRequestBase64(images, "x");
  auto r = ParseInferRequest(body, std::nullopt, {});
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->images.size(), 2u);
  EXPECT_EQ(Str(r->images[0]), Str(a));
  EXPECT_EQ(Str(r->images[1]), "hello world");
  EXPECT_FALSE(r->binary_output);
  // Moving the request keeps the views valid (they point into vectors).
  InferRequest moved = std::move(r).value();
  EXPECT_EQ(Str(moved.images[1]), "hello world");
}

TEST(Oip, Base64MatchesKnownVectors) {
  EXPECT_EQ(Base64Encode(Bytes("")), "");
  EXPECT_EQ(Base64Encode(Bytes("f")), "Zg==");
  EXPECT_EQ(Base64Encode(Bytes("fo")), "Zm8=");
  EXPECT_EQ(Base64Encode(Bytes("foobar")), "Zm9vYmFy");
  EXPECT_EQ(Str(*Base64Decode("Zm9vYg==")), "foob");
  EXPECT_EQ(Str(*Base64Decode("Zm9vYmE=")), "fooba");
  EXPECT_FALSE(Base64Decode("Zm9").ok());
  EXPECT_FALSE(Base64Decode("Zm=v").ok());
  EXPECT_FALSE(Base64Decode("Zm9v!A==").ok());
  EXPECT_FALSE(Base64Decode("=Zm9").ok());
}

struct BadCase {
  const char* what;
  std::string body;
  std::optional<std::string> header_length;
  Code code;
  const char* message;
};

TEST(Oip, MalformedRequestsAreRefusedWithTheFieldNamed) {
  const std::string ok_input =
      R"("name":"IMAGES","datatype":"BYTES","shape":[1],"parameters":{"content_type":"base64"},"data":["Zm9v"])";
  const std::string deep(200, '[');
  std::vector<BadCase> cases = {
      {"not json", "{\"inputs\": [", std::nullopt, Code::kInvalidArgument, "not valid JSON"},
      {"array", "[]", std::nullopt, Code::kInvalidArgument, "not a JSON object"},
      {"deep", "{\"a\":" + deep, std::nullopt, Code::kInvalidArgument, "nested deeper"},
      {"no inputs", "{}", std::nullopt, Code::kInvalidArgument, "\"inputs\""},
      {"two inputs", "{\"inputs\":[{" + ok_input + "},{" + ok_input + "}]}", std::nullopt,
       Code::kInvalidArgument, "array of one tensor"},
      {"wrong name", R"({"inputs":[{"name":"X","datatype":"BYTES","shape":[1]}]})", std::nullopt,
       Code::kInvalidArgument, "inputs[0].name"},
      {"wrong type", R"({"inputs":[{"name":"IMAGES","datatype":"FP32","shape":[1]}]})",
       std::nullopt, Code::kInvalidArgument, "datatype"},
      {"2-d shape", R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[1,2]}]})",
       std::nullopt, Code::kInvalidArgument, "shape must be [N]"},
      {"negative", R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[-1]}]})",
       std::nullopt, Code::kInvalidArgument, "shape[0]"},
      {"zero", R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[0]}]})", std::nullopt,
       Code::kInvalidArgument, "no images"},
      {"too many", R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[65]}]})",
       std::nullopt, Code::kTooLarge, "at most 64"},
      {"no base64 marker",
       R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[1],"data":["Zm9v"]}]})",
       std::nullopt, Code::kInvalidArgument, "content_type"},
      {"count mismatch",
       R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[2],"parameters":{"content_type":"base64"},"data":["Zm9v"]}]})",
       std::nullopt, Code::kInvalidArgument, "array of 2"},
      {"bad base64",
       R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[1],"parameters":{"content_type":"base64"},"data":["Zm9"]}]})",
       std::nullopt, Code::kInvalidArgument, "IMAGES.data[0]"},
      {"header length not a number", "{}", "12a", Code::kInvalidArgument, "not a byte count"},
      {"header length past end", "{}", "3", Code::kInvalidArgument, "longer than the body"},
      {"binary without header",
       R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[1],"parameters":{"binary_data_size":4}}]})",
       std::nullopt, Code::kInvalidArgument, "no Inference-Header-Content-Length"},
  };
  for (const BadCase& c : cases) {
    std::optional<std::string_view> hl;
    if (c.header_length) hl = *c.header_length;
    auto r = ParseInferRequest(c.body, hl, {});
    ASSERT_FALSE(r.ok()) << c.what;
    EXPECT_EQ(r.status().code(), c.code) << c.what << ": " << r.status().message();
    EXPECT_NE(r.status().message().find(c.message), std::string::npos)
        << c.what << ": " << r.status().message();
  }
}

// A binary request whose framing is wrong in one way.
std::string Framed(const std::string& header, const std::string& tail) {
  return header + tail;
}

TEST(Oip, BadBinaryFramingIsRefused) {
  auto header = [](std::size_t n, std::size_t size) {
    return R"({"inputs":[{"name":"IMAGES","datatype":"BYTES","shape":[)" + std::to_string(n) +
           R"(],"parameters":{"binary_data_size":)" + std::to_string(size) + "}}]}";
  };
  auto len = [](std::uint32_t n) { return std::string(reinterpret_cast<const char*>(&n), 4); };
  struct Case {
    const char* what;
    std::string header, tail;
    const char* message;
  } cases[] = {
      {"size mismatch", header(1, 9), len(4) + "abcd", "binary_data_size = 9 but 8"},
      {"inside length", header(1, 2), "ab", "inside its 4-byte length"},
      {"claims too much", header(1, 8), len(100) + "abcd", "claims 100 bytes"},
      {"trailing", header(1, 10), len(4) + "abcdef", "2 bytes after the last element"},
      {"missing element", header(2, 8), len(4) + "abcd", "element 1"},
  };
  for (const Case& c : cases) {
    std::string body = Framed(c.header, c.tail);
    std::string hl = std::to_string(c.header.size());
    auto r = ParseInferRequest(body, hl, {});
    ASSERT_FALSE(r.ok()) << c.what;
    EXPECT_NE(r.status().message().find(c.message), std::string::npos)
        << c.what << ": " << r.status().message();
  }
  // An element over the per-image limit is 413, not 400.
  RequestLimits small;
  small.max_image_bytes = 3;
  std::string h = header(1, 8);
  auto r = ParseInferRequest(h + len(4) + "abcd", std::to_string(h.size()), small);
  EXPECT_EQ(r.status().code(), Code::kTooLarge);
}

InferResponse SampleResponse() {
  InferResponse r;
  r.model_name = "framescope-oracle";
  r.model_version = "centernet-mbv3-abc";
  r.id = "7";
  r.detections = {{{0, 0.9f, 1, 2, 30, 40}, 0}, {{2, 0.45f, 100.5f, 50, 200, 80.25f}, 2}};
  r.errors = {"", "not a JPEG", ""};
  return r;
}

void ExpectSame(const InferResponse& a, const InferResponse& b) {
  EXPECT_EQ(a.model_version, b.model_version);
  ASSERT_EQ(a.detections.size(), b.detections.size());
  for (std::size_t i = 0; i < a.detections.size(); ++i) {
    const Detection &x = a.detections[i], &y = b.detections[i];
    EXPECT_EQ(x.image, y.image);
    EXPECT_EQ(x.class_id, y.class_id);
    EXPECT_FLOAT_EQ(x.score, y.score);
    EXPECT_FLOAT_EQ(x.x1, y.x1);
    EXPECT_FLOAT_EQ(x.y2, y.y2);
  }
  EXPECT_EQ(a.errors, b.errors);
}

// `response` encoded (JSON or binary) and parsed back, for a batch of 3.
Result<InferResponse> RoundTrip(const InferResponse& response, bool binary) {
  Encoded e = EncodeInferResponse(response, binary);
  EXPECT_EQ(e.header_length.has_value(), binary);
  std::optional<std::string> hl;
  if (e.header_length) hl = std::to_string(*e.header_length);
  std::optional<std::string_view> hv;
  if (hl) hv = *hl;
  return ParseInferResponse(e.body, hv, 3);
}

TEST(Oip, ResponseRoundTripsInJsonAndBinary) {
  for (bool binary : {false, true}) {
    auto r = RoundTrip(SampleResponse(), binary);
    ASSERT_TRUE(r.ok()) << binary << ": " << r.status().message();
    ExpectSame(*r, SampleResponse());
  }
}

// A batch in which the oracle found nothing (a highway frame without a car
// when only cars are asked for) round-trips too: zero rows in the binary
// part (UBSan once caught a memcpy to an empty vector's null data here).
TEST(Oip, AResponseWithoutDetectionsRoundTrips) {
  InferResponse empty = SampleResponse();
  empty.detections.clear();
  for (bool binary : {false, true}) {
    auto r = RoundTrip(empty, binary);
    ASSERT_TRUE(r.ok()) << binary << ": " << r.status().message();
    ExpectSame(*r, empty);
  }
}

TEST(Oip, ResponsesThatDoNotFitTheRequestAreRefused) {
  Encoded e = EncodeInferResponse(SampleResponse(), false);
  // The detections name image 2: a request of 2 images cannot have produced them.
  EXPECT_FALSE(ParseInferResponse(e.body, std::nullopt, 2).ok());
  EXPECT_FALSE(ParseInferResponse("{\"outputs\": []}", std::nullopt, 1).ok());
  EXPECT_FALSE(ParseInferResponse("<html>502 Bad Gateway</html>", std::nullopt, 1).ok());
  Encoded b = EncodeInferResponse(SampleResponse(), true);
  std::string hl = std::to_string(*b.header_length);
  EXPECT_FALSE(ParseInferResponse(b.body.substr(0, b.body.size() - 5), hl, 3).ok());  // truncated
  EXPECT_FALSE(ParseInferResponse(b.body + "xx", hl, 3).ok());                        // trailing
  // NaN or huge indices never reach a float-to-int conversion.
  const std::string nan_row =
      R"({"outputs":[{"name":"DETECTIONS","datatype":"FP32","shape":[1,7],"data":[1e30,0,1,0,0,1,1]}]})";
  EXPECT_FALSE(ParseInferResponse(nan_row, std::nullopt, 1).ok());
}

// A hostile or broken oracle declares 2^24 detections and sends none: the
// shape is checked against what is there before anything is allocated for
// it (the parser once reserved 470 MB first, issue 21).
TEST(Oip, ADeclaredShapeIsNotAllocatedBeforeItIsChecked) {
  const std::string huge_json =
      R"({"outputs":[{"name":"DETECTIONS","datatype":"FP32","shape":[16777216,7],"data":[]}]})";
  const std::string huge_binary =
      R"({"outputs":[{"name":"DETECTIONS","datatype":"FP32","shape":[16777216,7],)"
      R"("parameters":{"binary_data_size":28}}]})";
  const std::string header_length = std::to_string(huge_binary.size());
  const std::string binary_body = huge_binary + std::string(28, '\0');
  framescope::bench::ResetLargestAllocationBytes();
  auto json = ParseInferResponse(huge_json, std::nullopt, 1);
  auto binary = ParseInferResponse(binary_body, header_length, 1);
  const std::size_t largest = framescope::bench::ResetLargestAllocationBytes();
  ASSERT_FALSE(json.ok());
  EXPECT_NE(json.status().message().find("DETECTIONS.data must hold 117440512 numbers"),
            std::string::npos)
      << json.status().message();
  ASSERT_FALSE(binary.ok());
  EXPECT_NE(binary.status().message().find("28 binary bytes for shape [16777216, 7]"),
            std::string::npos)
      << binary.status().message();
  EXPECT_LT(largest, 64u * 1024) << "bytes in one allocation while refusing the shape";
}

// An output listed twice would store every label twice, or let the second
// ERRORS overwrite the first: both are refused.
TEST(Oip, AnOutputListedTwiceIsRefused) {
  const std::string row =
      R"({"name":"DETECTIONS","datatype":"FP32","shape":[1,7],"data":[0,0,0.5,0,0,10,10]})";
  const std::string errors = R"({"name":"ERRORS","datatype":"BYTES","shape":[1],"data":[""]})";
  auto twice = ParseInferResponse(R"({"outputs":[)" + row + "," + row + "]}", std::nullopt, 1);
  ASSERT_FALSE(twice.ok());
  EXPECT_EQ(twice.status().message(), "response: DETECTIONS listed twice");
  auto errors_twice = ParseInferResponse(
      R"({"outputs":[)" + row + "," + errors + "," + errors + "]}", std::nullopt, 1);
  ASSERT_FALSE(errors_twice.ok());
  EXPECT_EQ(errors_twice.status().message(), "response: ERRORS listed twice");
  auto once = ParseInferResponse(R"({"outputs":[)" + row + "," + errors + "]}", std::nullopt, 1);
  ASSERT_TRUE(once.ok()) << once.status().message();
  EXPECT_EQ(once->detections.size(), 1u);
}

TEST(Oip, AServerWithoutErrorsOutputLabelledEveryImage) {
  const std::string plain =
      R"({"model_version":"3","outputs":[{"name":"DETECTIONS","datatype":"FP32","shape":[1,7],"data":[1,0,0.5,0,0,10,10]}]})";
  auto r = ParseInferResponse(plain, std::nullopt, 2);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->model_version, "3");
  EXPECT_EQ(r->errors, (std::vector<std::string>{"", ""}));
  EXPECT_EQ(r->detections[0].image, 1);
}

TEST(Oip, ErrorBodies) {
  EXPECT_EQ(ErrorMessageOf(EncodeError("queue full")), "queue full");
  EXPECT_EQ(ErrorMessageOf("plain\x01text"), "plain?text");
}

}  // namespace
