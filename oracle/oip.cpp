#include "framescope/oracle/oip.h"

#include <bit>
#include <charconv>
#include <cstring>
#include <nlohmann/json.hpp>

#include "framescope/base/identity.h"
#include "framescope/base/json_depth.h"

namespace framescope::oracle {
namespace {

using Json = nlohmann::json;

// Deeper JSON than any OIP message needs is refused before parsing, so a
// hostile "[[[[..." cannot exhaust the parser's recursion.
constexpr int kMaxJsonDepth = 16;

std::string Dump(const Json& j) {
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

Result<Json> ParseJson(std::string_view text, std::string_view what) {
  if (!JsonNestingWithin(text, kMaxJsonDepth))
    return InvalidArgument(std::string(what) + ": JSON nested deeper than " +
                           std::to_string(kMaxJsonDepth));
  Json j = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return InvalidArgument(std::string(what) + ": not valid JSON");
  if (!j.is_object()) return InvalidArgument(std::string(what) + ": not a JSON object");
  return j;
}

// Splits a message into its JSON header and binary part.
Result<std::pair<std::string_view, std::string_view>> Split(
    std::string_view body, std::optional<std::string_view> header_length) {
  if (!header_length) return std::pair{body, std::string_view{}};
  std::size_t n = 0;
  auto [end, ec] =
      std::from_chars(header_length->data(), header_length->data() + header_length->size(), n);
  if (ec != std::errc() || end != header_length->data() + header_length->size() ||
      header_length->empty())
    return InvalidArgument(std::string(kHeaderLengthField) + ": '" +
                           std::string(header_length->substr(0, 32)) + "' is not a byte count");
  if (n > body.size())
    return InvalidArgument(std::string(kHeaderLengthField) + " = " + std::to_string(n) +
                           ": longer than the body (" + std::to_string(body.size()) + " bytes)");
  return std::pair{body.substr(0, n), body.substr(n)};
}

const Json* Member(const Json& j, const char* key) {
  auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

// parameters.<key> of a tensor or message, if present.
const Json* Param(const Json& j, const char* key) {
  const Json* p = Member(j, "parameters");
  if (!p || !p->is_object()) return nullptr;
  return Member(*p, key);
}

Result<std::size_t> Count(const Json* v, const std::string& what) {
  if (!v || !v->is_number_unsigned())
    return InvalidArgument(what + ": must be a non-negative integer");
  return static_cast<std::size_t>(v->get<std::uint64_t>());
}

// Reads N BYTES elements (4-byte little-endian length, then the bytes) that
// must fill `data` exactly.
Result<std::vector<std::span<const std::uint8_t>>> ReadBytesElements(std::string_view data,
                                                                     std::size_t n,
                                                                     std::size_t max_element,
                                                                     const std::string& what) {
  std::vector<std::span<const std::uint8_t>> out;
  out.reserve(n);
  const auto* p = reinterpret_cast<const std::uint8_t*>(data.data());
  std::size_t left = data.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (left < 4)
      return InvalidArgument(what + ": element " + std::to_string(i) +
                             ": the binary data ends inside its 4-byte length");
    std::uint32_t len = std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 |
                        std::uint32_t(p[3]) << 24;
    p += 4;
    left -= 4;
    if (len > max_element)
      return TooLarge(what + ": element " + std::to_string(i) + " is " + std::to_string(len) +
                      " bytes (at most " + std::to_string(max_element) + ")");
    if (len > left)
      return InvalidArgument(what + ": element " + std::to_string(i) + " claims " +
                             std::to_string(len) + " bytes, only " + std::to_string(left) +
                             " are left");
    out.emplace_back(p, len);
    p += len;
    left -= len;
  }
  if (left != 0)
    return InvalidArgument(what + ": " + std::to_string(left) + " bytes after the last element");
  return out;
}

void AppendBytesElement(std::string& out, std::span<const std::uint8_t> bytes) {
  const auto n = static_cast<std::uint32_t>(bytes.size());
  const char len[4] = {static_cast<char>(n & 0xff), static_cast<char>((n >> 8) & 0xff),
                       static_cast<char>((n >> 16) & 0xff), static_cast<char>((n >> 24) & 0xff)};
  out.append(len, 4);
  out.append(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

std::span<const std::uint8_t> AsBytes(std::string_view s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

bool WantsBinary(const Json& request) {
  if (const Json* b = Param(request, "binary_data_output"); b && b->is_boolean() && b->get<bool>())
    return true;
  const Json* outputs = Member(request, "outputs");
  if (!outputs || !outputs->is_array()) return false;
  for (const Json& o : *outputs)
    if (o.is_object())
      if (const Json* b = Param(o, "binary_data"); b && b->is_boolean() && b->get<bool>())
        return true;
  return false;
}

}  // namespace

Result<InferRequest> ParseInferRequest(std::string_view body,
                                       std::optional<std::string_view> header_length,
                                       const RequestLimits& limits) {
  FS_ASSIGN_OR_RETURN(auto parts, Split(body, header_length));
  auto [header, binary] = parts;
  FS_ASSIGN_OR_RETURN(auto parsed, ParseJson(header, "request"));
  const Json& j = parsed;
  InferRequest req;
  if (const Json* id = Member(j, "id"); id && id->is_string()) req.id = id->get<std::string>();
  req.binary_output = WantsBinary(j);
  for (auto [key, field] :
       {std::pair{"vehicle_id", &req.from.vehicle_id}, std::pair{"camera", &req.from.camera}}) {
    const Json* v = Param(j, key);
    if (!v) continue;
    const std::string what = std::string("request: parameters.") + key;
    if (!v->is_string()) return InvalidArgument(what + ": must be a string");
    const std::string& s = v->get_ref<const std::string&>();
    if (const std::string why = IdentityError(s); !why.empty())
      return InvalidArgument(what + " " + why);
    *field = s;
  }

  const Json* inputs = Member(j, "inputs");
  if (!inputs || !inputs->is_array() || inputs->size() != 1)
    return InvalidArgument("request: \"inputs\" must be an array of one tensor, IMAGES");
  const Json& in = (*inputs)[0];
  const Json* name = in.is_object() ? Member(in, "name") : nullptr;
  if (!name || !name->is_string() || name->get<std::string>() != kImagesInput)
    return InvalidArgument("request: inputs[0].name must be \"IMAGES\"");
  const Json* datatype = Member(in, "datatype");
  if (!datatype || !datatype->is_string() || datatype->get<std::string>() != "BYTES")
    return InvalidArgument("request: IMAGES.datatype must be \"BYTES\"");
  const Json* shape = Member(in, "shape");
  if (!shape || !shape->is_array() || shape->size() != 1)
    return InvalidArgument("request: IMAGES.shape must be [N]");
  FS_ASSIGN_OR_RETURN(auto n, Count(&(*shape)[0], "request: IMAGES.shape[0]"));
  if (n == 0) return InvalidArgument("request: IMAGES.shape[0] = 0: no images");
  if (n > limits.max_images)
    return TooLarge("request: IMAGES.shape[0] = " + std::to_string(n) + ": at most " +
                    std::to_string(limits.max_images) + " images per request");

  if (const Json* size = Param(in, "binary_data_size")) {
    FS_ASSIGN_OR_RETURN(auto s, Count(size, "request: IMAGES.parameters.binary_data_size"));
    if (!header_length)
      return InvalidArgument("request: IMAGES has binary_data_size but no " +
                             std::string(kHeaderLengthField) + " header");
    if (s != binary.size())
      return InvalidArgument("request: IMAGES.parameters.binary_data_size = " + std::to_string(s) +
                             " but " + std::to_string(binary.size()) +
                             " bytes follow the JSON header");
    FS_ASSIGN_OR_RETURN(auto images,
                        ReadBytesElements(binary, n, limits.max_image_bytes, "request: IMAGES"));
    req.images = std::move(images);
    return req;
  }
  if (!binary.empty())
    return InvalidArgument("request: " + std::to_string(binary.size()) +
                           " bytes after the JSON header, but no input has binary_data_size");
  const Json* ct = Param(in, "content_type");
  if (!ct || !ct->is_string() || ct->get<std::string>() != "base64")
    return InvalidArgument(
        "request: IMAGES in JSON must be base64 with \"parameters\": {\"content_type\": "
        "\"base64\"} (or use the binary tensor extension)");
  const Json* data = Member(in, "data");
  if (!data || !data->is_array() || data->size() != n)
    return InvalidArgument("request: IMAGES.data must be an array of " + std::to_string(n) +
                           " base64 strings");
  req.decoded.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Json& d = (*data)[i];
    if (!d.is_string())
      return InvalidArgument("request: IMAGES.data[" + std::to_string(i) + "]: not a string");
    const auto& text = d.get_ref<const std::string&>();
    if (text.size() / 4 * 3 > limits.max_image_bytes)
      return TooLarge("request: IMAGES.data[" + std::to_string(i) + "]: over " +
                      std::to_string(limits.max_image_bytes) + " bytes");
    auto bytes = Base64Decode(text);
    if (!bytes.ok())
      return bytes.status().WithContext("request: IMAGES.data[" + std::to_string(i) + "]");
    req.decoded.push_back(std::move(bytes).value());
  }
  for (const auto& d : req.decoded) req.images.emplace_back(d.data(), d.size());
  return req;
}

Encoded EncodeInferRequest(std::span<const std::span<const std::uint8_t>> images,
                           bool binary_output, std::string_view id, const RequestIdentity& from) {
  std::string data;
  std::size_t total = 0;
  for (const auto& im : images) total += 4 + im.size();
  data.reserve(total);
  for (const auto& im : images) AppendBytesElement(data, im);
  Json out_params = {{"binary_data", binary_output}};
  Json j = {
      {"id", std::string(id)},
      {"inputs", Json::array({{{"name", kImagesInput},
                               {"datatype", "BYTES"},
                               {"shape", Json::array({images.size()})},
                               {"parameters", {{"binary_data_size", data.size()}}}}})},
      {"outputs", Json::array({{{"name", kDetectionsOutput}, {"parameters", out_params}},
                               {{"name", kErrorsOutput}, {"parameters", out_params}}})},
  };
  Json params = Json::object();
  if (!from.vehicle_id.empty()) params["vehicle_id"] = from.vehicle_id;
  if (!from.camera.empty()) params["camera"] = from.camera;
  if (!params.empty()) j["parameters"] = std::move(params);
  Encoded e;
  e.body = Dump(j);
  e.header_length = e.body.size();
  e.body += data;
  return e;
}

std::string EncodeInferRequestBase64(std::span<const std::span<const std::uint8_t>> images,
                                     std::string_view id) {
  Json data = Json::array();
  for (const auto& im : images) data.push_back(Base64Encode(im));
  Json j = {{"id", std::string(id)},
            {"inputs", Json::array({{{"name", kImagesInput},
                                     {"datatype", "BYTES"},
                                     {"shape", Json::array({images.size()})},
                                     {"parameters", {{"content_type", "base64"}}},
                                     {"data", data}}})}};
  return Dump(j);
}

Encoded EncodeInferResponse(const InferResponse& r, bool binary) {
  Encoded e;
  const std::size_t m = r.detections.size();
  Json det = {{"name", kDetectionsOutput},
              {"datatype", "FP32"},
              {"shape", Json::array({m, static_cast<std::size_t>(kDetectionWidth)})}};
  Json err = {
      {"name", kErrorsOutput}, {"datatype", "BYTES"}, {"shape", Json::array({r.errors.size()})}};
  std::string tail;
  if (binary) {
    tail.reserve(m * kDetectionWidth * 4);
    for (const Detection& d : r.detections) {
      const float row[kDetectionWidth] = {static_cast<float>(d.image),
                                          static_cast<float>(d.class_id),
                                          d.score,
                                          d.x1,
                                          d.y1,
                                          d.x2,
                                          d.y2};
      // FP32 little-endian: the host order on every platform we build for.
      static_assert(std::endian::native == std::endian::little);
      tail.append(reinterpret_cast<const char*>(row), sizeof row);
    }
    det["parameters"] = {{"binary_data_size", tail.size()}};
    std::size_t before = tail.size();
    for (const std::string& s : r.errors) AppendBytesElement(tail, AsBytes(s));
    err["parameters"] = {{"binary_data_size", tail.size() - before}};
  } else {
    Json data = Json::array();
    for (const Detection& d : r.detections)
      for (float v : {static_cast<float>(d.image), static_cast<float>(d.class_id), d.score, d.x1,
                      d.y1, d.x2, d.y2})
        data.push_back(v);
    det["data"] = std::move(data);
    err["data"] = r.errors;
  }
  Json j = {{"model_name", r.model_name},
            {"model_version", r.model_version},
            {"id", r.id},
            {"parameters", {{"MODEL_VERSION", r.model_version}}},
            {"outputs", Json::array({det, err})}};
  e.body = Dump(j);
  if (binary) {
    e.header_length = e.body.size();
    e.body += tail;
  }
  return e;
}

Result<InferResponse> ParseInferResponse(std::string_view body,
                                         std::optional<std::string_view> header_length,
                                         std::size_t images) {
  FS_ASSIGN_OR_RETURN(auto parts, Split(body, header_length));
  auto [header, binary] = parts;
  FS_ASSIGN_OR_RETURN(auto parsed, ParseJson(header, "response"));
  const Json& j = parsed;
  InferResponse r;
  if (const Json* v = Member(j, "model_name"); v && v->is_string())
    r.model_name = v->get<std::string>();
  if (const Json* v = Param(j, "MODEL_VERSION"); v && v->is_string())
    r.model_version = v->get<std::string>();
  else if (const Json* mv = Member(j, "model_version"); mv && mv->is_string())
    r.model_version = mv->get<std::string>();
  if (const Json* v = Member(j, "id"); v && v->is_string()) r.id = v->get<std::string>();
  const Json* outputs = Member(j, "outputs");
  if (!outputs || !outputs->is_array())
    return InvalidArgument("response: \"outputs\" must be an array");
  bool have_detections = false;
  bool have_errors = false;
  std::size_t offset = 0;  // into the binary part, outputs in order
  for (const Json& o : *outputs) {
    if (!o.is_object()) return InvalidArgument("response: an output is not an object");
    const Json* name = Member(o, "name");
    if (!name || !name->is_string()) return InvalidArgument("response: an output has no name");
    const std::string& n = name->get_ref<const std::string&>();
    std::optional<std::string_view> bin;
    if (const Json* size = Param(o, "binary_data_size")) {
      FS_ASSIGN_OR_RETURN(auto s, Count(size, "response: " + n + ".parameters.binary_data_size"));
      if (s > binary.size() - offset)
        return InvalidArgument("response: " + n + ": binary_data_size = " + std::to_string(s) +
                               " runs past the end of the body");
      bin = binary.substr(offset, s);
      offset += s;
    }
    const Json* shape = Member(o, "shape");
    if (!shape || !shape->is_array()) return InvalidArgument("response: " + n + ": no shape");
    if (n == kDetectionsOutput) {
      const Json* dt = Member(o, "datatype");
      if (!dt || !dt->is_string() || dt->get<std::string>() != "FP32")
        return InvalidArgument("response: DETECTIONS.datatype must be \"FP32\"");
      if (shape->size() != 2 || !(*shape)[1].is_number_unsigned() ||
          (*shape)[1].get<std::uint64_t>() != kDetectionWidth)
        return InvalidArgument("response: DETECTIONS.shape must be [M, 7]");
      FS_ASSIGN_OR_RETURN(auto m, Count(&(*shape)[0], "response: DETECTIONS.shape[0]"));
      if (m > (1u << 24)) return TooLarge("response: DETECTIONS: too many rows");
      if (have_detections) return InvalidArgument("response: DETECTIONS listed twice");
      const std::size_t count = m * kDetectionWidth;
      // The declared shape is checked against the bytes or numbers that are
      // really there before anything is allocated for it: a shape alone
      // must not make the daemon reserve memory (docs/oracle-protocol.md).
      if (bin && bin->size() != count * sizeof(float))
        return InvalidArgument("response: DETECTIONS: " + std::to_string(bin->size()) +
                               " binary bytes for shape [" + std::to_string(m) + ", 7]");
      const Json* data = bin ? nullptr : Member(o, "data");
      if (!bin && (!data || !data->is_array() || data->size() != count))
        return InvalidArgument("response: DETECTIONS.data must hold " + std::to_string(count) +
                               " numbers");
      std::vector<float> values(count);
      if (bin) {
        // No rows is no bytes, and an empty vector's data() may be null,
        // which memcpy must not be given even for 0 bytes.
        if (!values.empty()) std::memcpy(values.data(), bin->data(), bin->size());
      } else {
        for (std::size_t i = 0; i < values.size(); ++i) {
          if (!(*data)[i].is_number())
            return InvalidArgument("response: DETECTIONS.data[" + std::to_string(i) +
                                   "]: not a number");
          values[i] = (*data)[i].get<float>();
        }
      }
      for (std::size_t i = 0; i < m; ++i) {
        const float* row = &values[i * kDetectionWidth];
        // Not finite or out of range: a float-to-int conversion would be UB.
        if (!(row[0] >= 0 && row[0] < static_cast<float>(images)) ||
            !(row[1] >= 0 && row[1] < 1e6f))
          return InvalidArgument("response: DETECTIONS row " + std::to_string(i) +
                                 ": image or class index out of range");
        Detection d;
        d.image = static_cast<std::int32_t>(row[0]);
        d.class_id = static_cast<std::int32_t>(row[1]);
        d.score = row[2];
        d.x1 = row[3];
        d.y1 = row[4];
        d.x2 = row[5];
        d.y2 = row[6];
        r.detections.push_back(d);
      }
      have_detections = true;
    } else if (n == kErrorsOutput) {
      if (have_errors) return InvalidArgument("response: ERRORS listed twice");
      have_errors = true;
      if (shape->size() != 1 || !(*shape)[0].is_number_unsigned() ||
          (*shape)[0].get<std::uint64_t>() != images)
        return InvalidArgument("response: ERRORS.shape must be [" + std::to_string(images) + "]");
      if (bin) {
        FS_ASSIGN_OR_RETURN(auto el, ReadBytesElements(*bin, images, 1u << 16, "response: ERRORS"));
        for (const auto& e : el)
          r.errors.emplace_back(reinterpret_cast<const char*>(e.data()), e.size());
      } else {
        const Json* data = Member(o, "data");
        if (!data || !data->is_array() || data->size() != images)
          return InvalidArgument("response: ERRORS.data must hold " + std::to_string(images) +
                                 " strings");
        for (const Json& e : *data) {
          if (!e.is_string()) return InvalidArgument("response: ERRORS.data: not a string");
          r.errors.push_back(e.get<std::string>());
        }
      }
    }
  }
  if (offset != binary.size())
    return InvalidArgument("response: " + std::to_string(binary.size() - offset) +
                           " binary bytes that no output claims");
  if (!have_detections) return InvalidArgument("response: no DETECTIONS output");
  // A server without per-image errors (a plain Triton model) labelled them all.
  if (r.errors.empty()) r.errors.assign(images, "");
  return r;
}

std::string EncodeError(std::string_view message) {
  return Dump(Json{{"error", std::string(message)}});
}

std::string ErrorMessageOf(std::string_view body) {
  if (JsonNestingWithin(body, kMaxJsonDepth)) {
    Json j = Json::parse(body.begin(), body.end(), nullptr, false);
    if (!j.is_discarded() && j.is_object())
      if (const Json* e = Member(j, "error"); e && e->is_string()) return e->get<std::string>();
  }
  std::string out;
  for (char c : body.substr(0, 200)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return out;
}

std::string Base64Encode(std::span<const std::uint8_t> in) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    std::uint32_t v = std::uint32_t(in[i]) << 16 | std::uint32_t(in[i + 1]) << 8 | in[i + 2];
    for (int k = 3; k >= 0; --k) out += kAlphabet[(v >> (6 * k)) & 63];
  }
  if (std::size_t rest = in.size() - i; rest > 0) {
    std::uint32_t v = std::uint32_t(in[i]) << 16 | (rest == 2 ? std::uint32_t(in[i + 1]) << 8 : 0);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += rest == 2 ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

Result<std::vector<std::uint8_t>> Base64Decode(std::string_view text) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  if (text.size() % 4 != 0)
    return InvalidArgument("base64: length " + std::to_string(text.size()) +
                           " is not a multiple of 4");
  std::vector<std::uint8_t> out;
  out.reserve(text.size() / 4 * 3);
  for (std::size_t i = 0; i < text.size(); i += 4) {
    int v[4];
    int pad = 0;
    for (int k = 0; k < 4; ++k) {
      char c = text[i + k];
      const bool last_quad = i + 4 == text.size();
      if (c == '=' && last_quad && k >= 2 && (k == 3 || text[i + 3] == '=')) {
        v[k] = 0;
        ++pad;
        continue;
      }
      v[k] = value(c);
      if (v[k] < 0 || pad > 0)
        return InvalidArgument("base64: bad character at offset " + std::to_string(i + k));
    }
    std::uint32_t w = std::uint32_t(v[0]) << 18 | std::uint32_t(v[1]) << 12 |
                      std::uint32_t(v[2]) << 6 | std::uint32_t(v[3]);
    out.push_back(static_cast<std::uint8_t>(w >> 16));
    if (pad < 2) out.push_back(static_cast<std::uint8_t>((w >> 8) & 0xff));
    if (pad < 1) out.push_back(static_cast<std::uint8_t>(w & 0xff));
  }
  return out;
}

}  // namespace framescope::oracle
