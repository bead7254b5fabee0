#include "framescope/config/toml_node.h"

#include <cstdio>
#include <sstream>

namespace framescope::config {

const char* TomlTypeName(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    default:
      return "a date or time";
  }
}

namespace {

std::string RenderUncut(const toml::node& n) {
  if (auto s = n.value_exact<std::string>()) return "\"" + *s + "\"";
  if (auto f = n.value_exact<double>()) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.15g", *f);
    std::string r = buf;
    // "2.0" stays a float when read back; "inf" and "nan" are TOML's own.
    if (r.find_first_of(".ein") == std::string::npos) r += ".0";
    return r;
  }
  if (const toml::array* a = n.as_array()) {
    std::string r = "[";
    for (std::size_t i = 0; i < a->size(); ++i) r += (i ? ", " : "") + RenderUncut((*a)[i]);
    return r + "]";
  }
  std::ostringstream out;
  n.visit([&](const auto& v) { out << v; });
  return out.str();
}

}  // namespace

std::string RenderToml(const toml::node& n) {
  std::string r = RenderUncut(n);
  if (r.size() > 60) r = r.substr(0, 57) + "...";
  return r;
}

std::optional<double> TomlNumber(const toml::node& n) {
  if (auto i = n.value_exact<std::int64_t>()) return static_cast<double>(*i);
  if (auto f = n.value_exact<double>()) return *f;
  return std::nullopt;
}

}  // namespace framescope::config
