#include <cstdio>
#include <map>
#include <sstream>

#include "schema.h"

namespace framescope::config::internal {
namespace {

std::string Number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  // Round-trips exactly, but prefer the shortest form that does.
  for (int prec = 1; prec < 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::strtod(buf, nullptr) == v) {
      s = buf;
      break;
    }
  }
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // stays a TOML float
  return s;
}

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (static_cast<unsigned char>(ch) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", ch);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

struct Formatter {
  std::string operator()(std::int64_t* v) const { return std::to_string(*v); }
  std::string operator()(double* v) const { return Number(*v); }
  std::string operator()(bool* v) const { return *v ? "true" : "false"; }
  std::string operator()(std::string* v) const { return Quote(*v); }
  std::string operator()(const ChoiceRef& v) const {
    return Quote(std::string(v.names[v.get(v.field)]));
  }
  std::string operator()(std::optional<double>* v) const {
    return v->has_value() ? Number(**v) : "\"auto\"";
  }
  std::string operator()(std::vector<double>* v) const {
    std::string s = "[";
    for (std::size_t i = 0; i < v->size(); ++i) s += (i ? ", " : "") + Number((*v)[i]);
    return s + "]";
  }
  std::string operator()(std::vector<std::int64_t>* v) const {
    std::string s = "[";
    for (std::size_t i = 0; i < v->size(); ++i) s += (i ? ", " : "") + std::to_string((*v)[i]);
    return s + "]";
  }
};

}  // namespace

std::string FormatValue(const Ref& ref) {
  return std::visit(Formatter{}, ref);
}

}  // namespace framescope::config::internal

namespace framescope::config {

std::string ToToml(const Config& config) {
  Config copy = config;  // Ref points into a mutable Config; formatting does not change it
  std::ostringstream out;
  std::string section;
  for (const internal::Key& k : internal::Keys()) {
    std::string path = k.path;
    std::string sec = path.substr(0, path.rfind('.'));
    if (sec != section) {
      out << (section.empty() ? "" : "\n") << "[" << sec << "]\n";
      section = sec;
    }
    out << path.substr(path.rfind('.') + 1) << " = " << internal::FormatValue(k.ref(copy)) << "\n";
  }
  return out.str();
}

std::vector<KeyDoc> Schema() {
  Config defaults;
  std::vector<KeyDoc> docs;
  for (const internal::Key& k : internal::Keys())
    docs.push_back({k.path, internal::FormatValue(k.ref(defaults)), k.doc});
  return docs;
}

}  // namespace framescope::config
