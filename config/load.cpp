// Parsing with toml++ and validation against the key table. toml++ reports
// syntax errors by exception; they are caught here and never leave the module.
#include <toml++/toml.h>

#include <cmath>
#include <map>
#include <sstream>

#include "framescope/base/read_file.h"
#include "framescope/config/toml_node.h"
#include "schema.h"

namespace framescope::config {
namespace {

using internal::Key;
using internal::Ref;

// Keys of byte sizes also take a string with a unit (ParseByteSize).
bool IsByteKey(const std::string& path) {
  return path.ends_with("_bytes") || path.ends_with("_bytes_per_hour");
}

// Stores `n` through `ref`; returns what was expected when the type is wrong.
struct Assign {
  const toml::node& n;
  bool byte_size = false;
  std::string operator()(std::int64_t* v) const {
    if (auto i = n.value_exact<std::int64_t>()) {
      *v = *i;
      return "";
    }
    if (!byte_size) return "expected an integer, got " + std::string(TomlTypeName(n));
    if (auto s = n.value_exact<std::string>(); s && ParseByteSize(*s, *v)) return "";
    return "expected a byte size: an integer number of bytes or a string such as \"1 GiB\" or "
           "\"500 MB\" (kB, MB, GB, TB: powers of 1000; KiB, MiB, GiB, TiB: of 1024)";
  }
  std::string operator()(double* v) const {
    if (auto d = TomlNumber(n)) {
      *v = *d;
      return "";
    }
    return "expected a number, got " + std::string(TomlTypeName(n));
  }
  std::string operator()(bool* v) const {
    if (auto b = n.value_exact<bool>()) {
      *v = *b;
      return "";
    }
    return "expected true or false, got " + std::string(TomlTypeName(n));
  }
  std::string operator()(std::string* v) const {
    if (auto s = n.value_exact<std::string>()) {
      *v = *s;
      return "";
    }
    return "expected a string, got " + std::string(TomlTypeName(n));
  }
  std::string operator()(const internal::ChoiceRef& v) const {
    auto s = n.value_exact<std::string>();
    if (!s) return "expected a string, got " + std::string(TomlTypeName(n));
    for (std::size_t i = 0; i < v.names.size(); ++i)
      if (*s == v.names[i]) {
        v.set(v.field, i);
        return "";
      }
    return "must be one of " + ChoiceList(v.names);
  }
  std::string operator()(std::optional<double>* v) const {
    if (auto s = n.value_exact<std::string>(); s && *s == "auto") {
      v->reset();
      return "";
    }
    if (auto d = TomlNumber(n)) {
      *v = *d;
      return "";
    }
    return "expected \"auto\" or a number";
  }
  std::string operator()(std::vector<double>* v) const {
    const toml::array* a = n.as_array();
    if (!a) return "expected an array of numbers, got " + std::string(TomlTypeName(n));
    std::vector<double> out;
    for (const toml::node& e : *a) {
      auto d = TomlNumber(e);
      if (!d) return "expected an array of numbers, found " + std::string(TomlTypeName(e));
      out.push_back(*d);
    }
    *v = std::move(out);
    return "";
  }
  std::string operator()(std::vector<std::int64_t>* v) const {
    const toml::array* a = n.as_array();
    if (!a) return "expected an array of integers, got " + std::string(TomlTypeName(n));
    std::vector<std::int64_t> out;
    for (const toml::node& e : *a) {
      auto i = e.value_exact<std::int64_t>();
      if (!i) return "expected an array of integers, found " + std::string(TomlTypeName(e));
      out.push_back(*i);
    }
    *v = std::move(out);
    return "";
  }
};

class Loader {
 public:
  explicit Loader(std::string name) : name_(std::move(name)) {}

  void Walk(const toml::table& table, const std::string& prefix) {
    for (const auto& [key, node] : table) {
      std::string path =
          prefix.empty() ? std::string(key.str()) : prefix + "." + std::string(key.str());
      const Key* spec = Find(path);
      if (spec) {
        std::string err = std::visit(Assign{node, IsByteKey(path)}, spec->ref(config_));
        if (!err.empty())
          Error(node, path + " = " + RenderToml(node) + ": " + err);
        else
          lines_[path] = node.source().begin.line;
      } else if (internal::IsSection(path)) {
        if (const toml::table* sub = node.as_table())
          Walk(*sub, path);
        else
          Error(node, path + ": expected a table [" + path + "], got " + TomlTypeName(node));
      } else if (node.is_table()) {
        Error(node, "unknown section [" + path + "]");
      } else {
        std::string msg = "unknown key '" + path + "'";
        if (auto s = internal::Suggest(path)) msg += " (did you mean '" + *s + "'?)";
        Error(node, msg);
      }
    }
  }

  // Runs every constraint; defaults are valid, so only set keys can fail
  // (or a default that a set key made invalid, as stride against window).
  void Check() {
    for (const Key& k : internal::Keys()) {
      if (!k.check) continue;
      std::string err = k.check(config_);
      if (err.empty()) continue;
      auto it = lines_.find(k.path);
      std::string where = name_ + (it != lines_.end() ? ":" + std::to_string(it->second) : "");
      errors_.push_back(where + ": " + k.path + " = " + internal::FormatValue(k.ref(config_)) +
                        ": " + err);
    }
  }

  void Error(const toml::node& n, const std::string& msg) {
    errors_.push_back(name_ + ":" + std::to_string(n.source().begin.line) + ": " + msg);
  }
  void SyntaxError(const toml::parse_error& e) {
    errors_.push_back(name_ + ":" + std::to_string(e.source().begin.line) + ": " +
                      std::string(e.description()));
  }

  Result<Config> Finish() {
    if (errors_.empty()) return config_;
    std::string all;
    for (const std::string& e : errors_) all += (all.empty() ? "" : "\n") + e;
    return InvalidArgument(all);
  }

 private:
  static const Key* Find(const std::string& path) {
    for (const Key& k : internal::Keys())
      if (path == k.path) return &k;
    return nullptr;
  }

  std::string name_;
  Config config_;
  std::map<std::string, std::uint32_t> lines_;
  std::vector<std::string> errors_;
};

}  // namespace

Result<Config> LoadString(const std::string& text, const std::string& display_name) {
  Loader loader(display_name);
  try {
    toml::table table = toml::parse(text, display_name);
    loader.Walk(table, "");
    loader.Check();
  } catch (const toml::parse_error& e) {
    loader.SyntaxError(e);
  }
  return loader.Finish();
}

Result<Config> LoadFile(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto text, ReadFile(path, "config file"));
  // Messages name the file as the user gave it.
  return LoadString(text, path);
}

}  // namespace framescope::config
