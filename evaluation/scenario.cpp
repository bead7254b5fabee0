// Scenario files with toml++. Every key is checked against the table below
// it belongs to; unknown keys are errors with a suggestion-free message
// naming the table, because a misspelt key silently ignored would change an
// experiment without anyone noticing.
#include "framescope/evaluation/scenario.h"

#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include "framescope/base/read_file.h"
#include "framescope/config/toml_node.h"
#include "framescope/evaluation/bdd100k.h"

namespace framescope::scenario {
namespace {

std::string Basename(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

class Parser {
 public:
  Parser(std::string display_name, std::string base_dir)
      : name_(std::move(display_name)), base_dir_(std::move(base_dir)) {}

  void Error(const toml::node& n, const std::string& key, const std::string& msg) {
    errors_.push_back(name_ + ":" + std::to_string(n.source().begin.line) + ": " + key + " = " +
                      config::RenderToml(n) + ": " + msg);
  }
  void Error(int line, const std::string& msg) {
    errors_.push_back(name_ + ":" + std::to_string(line) + ": " + msg);
  }
  void SyntaxError(const toml::parse_error& e) {
    errors_.push_back(name_ + ":" + std::to_string(e.source().begin.line) + ": " +
                      std::string(e.description()));
  }

  // Every key of `t` must be in `known`.
  void OnlyKeys(const toml::table& t, const std::string& table,
                const std::set<std::string>& known) {
    for (const auto& [k, v] : t) {
      if (known.count(std::string(k.str()))) continue;
      std::string list;
      for (const auto& n : known) list += (list.empty() ? "" : ", ") + n;
      Error(static_cast<int>(v.source().begin.line),
            table + "." + std::string(k.str()) + ": unknown key (" + table + " has " + list + ")");
    }
  }

  std::optional<std::string> String(const toml::table& t, const std::string& table,
                                    const std::string& key) {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    if (auto s = n->value_exact<std::string>()) return *s;
    Error(*n, table + "." + key, "must be a string");
    return std::nullopt;
  }
  std::optional<std::int64_t> Integer(const toml::table& t, const std::string& table,
                                      const std::string& key, std::int64_t min) {
    const toml::node* n = t.get(key);
    if (!n) return std::nullopt;
    auto i = n->value_exact<std::int64_t>();
    if (!i || *i < min) {
      Error(*n, table + "." + key, "must be an integer >= " + std::to_string(min));
      return std::nullopt;
    }
    return *i;
  }

  std::string Path(const std::string& p) const {
    if (p.empty() || std::filesystem::path(p).is_absolute()) return p;
    return (std::filesystem::path(base_dir_) / p).lexically_normal().string();
  }
  // camera.source with a relative PATH resolved against the file's folder.
  std::string Source(const std::string& s) const {
    for (const char* scheme : {"file:", "images:"})
      if (s.rfind(scheme, 0) == 0) return scheme + Path(s.substr(std::string(scheme).size()));
    return s;
  }

  // source, frames, transform of a phase or the source domain.
  std::optional<Segment> ReadSegment(const toml::table& t, const std::string& table, int line) {
    Segment seg;
    bool ok = true;
    auto source = String(t, table, "source");
    if (!source) {
      if (!t.get("source")) Error(line, table + ".source: missing (e.g. \"file:footage.avi\")");
      ok = false;
    } else if (source->rfind("file:", 0) != 0 && source->rfind("images:", 0) != 0) {
      Error(*t.get("source"), table + ".source",
            "must be \"file:PATH\" or \"images:DIR\" (a recording, as camera.source)");
      ok = false;
    } else {
      seg.source = Source(*source);
    }
    if (const toml::node* n = t.get("frames")) {
      const toml::array* a = n->as_array();
      std::optional<std::int64_t> first, end;
      if (a && a->size() == 2) {
        first = (*a)[0].value_exact<std::int64_t>();
        end = (*a)[1].value_exact<std::int64_t>();
      }
      if (!first || !end || *first < 0 || *end <= *first) {
        Error(*n, table + ".frames", "must be [first, end] with 0 <= first < end (end exclusive)");
        ok = false;
      } else {
        seg.frames = {*first, *end};
      }
    }
    if (auto text = String(t, table, "transform")) {
      auto tr = Transform::Parse(*text);
      if (!tr.ok()) {
        Error(*t.get("transform"), table + ".transform", tr.status().message());
        ok = false;
      } else {
        seg.transform = std::move(*tr);
      }
    } else if (t.get("transform")) {
      ok = false;
    }
    if (!ok) return std::nullopt;
    seg.label = Basename(seg.source.substr(seg.source.find(':') + 1));
    seg.label += " " + std::to_string(seg.frames.first) + "-" +
                 (seg.frames.end < 0 ? std::string("end") : std::to_string(seg.frames.end));
    if (!seg.transform.identity()) seg.label += " " + seg.transform.text();
    return seg;
  }

  void ReadScenario(const toml::table& root, Scenario& s) {
    const toml::table* t = root["scenario"].as_table();
    if (!t) {
      Error(1, "[scenario]: missing (it names the scenario, its seeds, rates and methods)");
      return;
    }
    OnlyKeys(*t, "scenario", {"name", "seeds", "rates", "methods", "config", "reference"});
    if (auto r = String(*t, "scenario", "reference")) {
      if (*r != "stream" && *r != "source_domain")
        Error(*t->get("reference"), "scenario.reference",
              "must be \"stream\" (the daemon's reservoir of the first frames, or "
              "valuation.mmd.profile) or \"source_domain\"");
      else
        s.reference = *r;
    }
    if (auto name = String(*t, "scenario", "name")) {
      if (name->empty() || name->find_first_of("/\\ \t\n") != std::string::npos)
        Error(*t->get("name"), "scenario.name", "must be a non-empty word (no spaces or slashes)");
      s.name = *name;
    } else if (!t->get("name")) {
      Error(static_cast<int>(t->source().begin.line), "scenario.name: missing");
    }
    if (const toml::node* n = t->get("seeds")) {
      s.seeds.clear();
      const toml::array* a = n->as_array();
      std::set<std::int64_t> seen;
      bool ok = a && !a->empty();
      for (std::size_t i = 0; ok && i < a->size(); ++i) {
        auto v = (*a)[i].value_exact<std::int64_t>();
        ok = v && *v >= 0 && seen.insert(*v).second;
        if (ok) s.seeds.push_back(*v);
      }
      if (!ok) Error(*n, "scenario.seeds", "must be a non-empty array of distinct integers >= 0");
    }
    if (const toml::node* n = t->get("rates")) {
      s.rates.clear();
      const toml::array* a = n->as_array();
      std::set<double> seen;
      bool ok = a && !a->empty();
      for (std::size_t i = 0; ok && i < a->size(); ++i) {
        auto v = config::TomlNumber((*a)[i]);
        ok = v && *v > 0 && *v <= 1 && seen.insert(*v).second;
        if (ok) s.rates.push_back(*v);
      }
      if (!ok) Error(*n, "scenario.rates", "must be a non-empty array of distinct rates in (0, 1]");
    }
    if (auto c = String(*t, "scenario", "config"); c && !c->empty()) {
      s.config_path = Path(*c);
      auto config = config::LoadFile(s.config_path);
      if (!config.ok())
        Error(*t->get("config"), "scenario.config", config.status().message());
      else
        s.config = std::move(*config);
    }
    if (const toml::node* n = t->get("methods")) {
      const toml::array* a = n->as_array();
      if (!a || a->empty()) Error(*n, "scenario.methods", "must be a non-empty array of strings");
      std::set<std::string> seen;
      for (std::size_t i = 0; a && i < a->size(); ++i) {
        auto text = (*a)[i].value_exact<std::string>();
        if (!text) {
          Error((*a)[i], "scenario.methods[" + std::to_string(i) + "]", "must be a string");
          continue;
        }
        auto m = ParseMethod(*text);
        config::Config trial = s.config;
        const Status applied = m.ok() ? m->ApplyTo(trial, 0.1, 1) : Status::Ok();
        if (!m.ok()) {
          Error((*a)[i], "scenario.methods[" + std::to_string(i) + "]", m.status().message());
        } else if (!seen.insert(m->name).second) {
          Error((*a)[i], "scenario.methods[" + std::to_string(i) + "]", "named twice");
        } else if (!applied.ok()) {
          Error((*a)[i], "scenario.methods[" + std::to_string(i) + "]", applied.message());
        } else {
          s.methods.push_back(std::move(*m));
        }
      }
    } else {
      Error(static_cast<int>(t->source().begin.line),
            "scenario.methods: missing (e.g. [\"random\", \"framescope:paper\"])");
    }
  }

  void ReadSourceDomain(const toml::table& root, Scenario& s) {
    const toml::table* t = root["source_domain"].as_table();
    if (!t) {
      Error(1, "[source_domain]: missing (the footage the first head is trained on)");
      return;
    }
    OnlyKeys(*t, "source_domain", {"source", "frames", "transform", "every", "steps"});
    if (auto seg = ReadSegment(*t, "source_domain", static_cast<int>(t->source().begin.line)))
      s.source_domain.segments.push_back(std::move(*seg));
    if (auto every = Integer(*t, "source_domain", "every", 1)) s.source_domain.every = *every;
    // 0: the first head is learning.head as it is (a pretrained head).
    if (auto steps = Integer(*t, "source_domain", "steps", 0)) s.source_domain.steps = *steps;
  }

  void ReadValidation(const toml::table& root, Scenario& s) {
    const toml::table* t = root["validation"].as_table();
    if (!t) return;
    OnlyKeys(*t, "validation", {"share", "chunk_frames", "ground_truth", "segment"});
    ground_truth_given_ = t->get("ground_truth") != nullptr;
    if (const toml::node* n = t->get("segment")) {
      const toml::array* a = n->as_array();
      if (!a)
        Error(*n, "validation.segment", "must be an array of tables ([[validation.segment]])");
      for (std::size_t i = 0; a && i < a->size(); ++i) {
        const std::string table = "validation.segment[" + std::to_string(i + 1) + "]";
        const toml::table* st = (*a)[i].as_table();
        if (!st) {
          Error((*a)[i], table, "must be a table");
          continue;
        }
        OnlyKeys(*st, table, {"phase", "source", "frames", "transform"});
        ValidationSegment vs;
        if (auto phase = Integer(*st, table, "phase", 1))
          vs.phase = static_cast<int>(*phase);
        else if (!st->get("phase"))
          Error(static_cast<int>(st->source().begin.line),
                table + ".phase: missing (the phase it counts for)");
        validation_lines_.push_back(static_cast<int>(st->source().begin.line));
        if (auto seg = ReadSegment(*st, table, static_cast<int>(st->source().begin.line))) {
          vs.segment = std::move(*seg);
          s.validation.segments.push_back(std::move(vs));
        }
      }
    }
    if (const toml::node* n = t->get("share")) {
      auto v = config::TomlNumber(*n);
      if (!v || !(*v > 0 && *v < 1))
        Error(*n, "validation.share", "must be a number in (0, 1)");
      else
        s.validation.share = *v;
    }
    if (auto c = Integer(*t, "validation", "chunk_frames", 1)) s.validation.chunk_frames = *c;
    if (auto g = String(*t, "validation", "ground_truth")) {
      if (*g != "oracle" && *g != "dataset")
        Error(*t->get("ground_truth"), "validation.ground_truth",
              "must be \"oracle\" (its labels on the untransformed frame) or \"dataset\" (the "
              "recording's own boxes)");
      else
        s.validation.ground_truth = *g;
    }
  }

  void ReadOracle(const toml::table& root, Scenario& s) {
    const toml::table* t = root["oracle"].as_table();
    if (!t) return;
    OnlyKeys(*t, "oracle", {"url", "ca_file", "token_file", "insecure"});
    if (auto url = String(*t, "oracle", "url")) {
      if (!url->empty() && url->rfind("https://", 0) != 0 && url->rfind("http://", 0) != 0)
        Error(*t->get("url"), "oracle.url", "must start with https:// (or http://), or be empty");
      s.oracle.url = *url;
    }
    if (auto ca = String(*t, "oracle", "ca_file")) s.oracle.ca_file = Path(*ca);
    if (auto tok = String(*t, "oracle", "token_file")) s.oracle.token_file = Path(*tok);
    if (const toml::node* n = t->get("insecure")) {
      if (auto b = n->value_exact<bool>())
        s.oracle.insecure = *b;
      else
        Error(*n, "oracle.insecure", "must be true or false");
    }
  }

  void ReadPhases(const toml::table& root, Scenario& s) {
    const toml::node* n = root.get("phase");
    const toml::array* a = n ? n->as_array() : nullptr;
    if (!a || a->empty()) {
      Error(n ? static_cast<int>(n->source().begin.line) : 1,
            "[[phase]]: at least one phase is needed (source, frames, transform)");
      return;
    }
    for (std::size_t i = 0; i < a->size(); ++i) {
      const std::string table = "phase[" + std::to_string(i + 1) + "]";
      const toml::table* t = (*a)[i].as_table();
      if (!t) {
        Error((*a)[i], table, "must be a table");
        continue;
      }
      OnlyKeys(*t, table, {"name", "source", "frames", "transform"});
      Phase p;
      p.name = String(*t, table, "name").value_or("phase " + std::to_string(i + 1));
      if (auto seg = ReadSegment(*t, table, static_cast<int>(t->source().begin.line)))
        p.segments.push_back(std::move(*seg));
      s.phases.push_back(std::move(p));
    }
  }

  void ReadBdd100k(const toml::table& root, Scenario& s) {
    const toml::table* t = root["bdd100k"].as_table();
    const int line = t ? static_cast<int>(t->source().begin.line) : 1;
    OnlyKeys(*t, "bdd100k",
             {"root", "split", "domain", "phases", "validation_videos", "max_videos"});
    Bdd100kOptions o;
    if (auto r = String(*t, "bdd100k", "root"))
      o.root = Path(*r);
    else if (!t->get("root"))
      Error(line, "bdd100k.root: missing (the folder holding images/ and labels/)");
    if (auto v = String(*t, "bdd100k", "split")) o.split = *v;
    if (auto v = String(*t, "bdd100k", "domain")) o.domain = *v;
    if (auto v = Integer(*t, "bdd100k", "phases", 1)) o.phases = static_cast<int>(*v);
    if (auto v = Integer(*t, "bdd100k", "validation_videos", 1))
      o.validation_videos = static_cast<int>(*v);
    if (auto v = Integer(*t, "bdd100k", "max_videos", 0)) o.max_videos = static_cast<int>(*v);
    if (root.get("phase")) Error(line, "[bdd100k] makes the phases: remove the [[phase]] tables");
    if (!s.validation.segments.empty())
      Error(line, "[bdd100k] holds out its own records: remove [[validation.segment]]");
    if (!errors_.empty() || o.root.empty()) return;
    auto b = LoadBdd100k(o);
    if (!b.ok()) {
      Error(line, b.status().message());
      return;
    }
    s.phases = std::move(b->phases);
    s.validation.segments = std::move(b->validation);
    if (!ground_truth_given_) s.validation.ground_truth = "dataset";
  }

  // Checks that need every table read.
  void CheckWhole(const toml::table& root, Scenario& s) {
    for (std::size_t i = 0; i < s.validation.segments.size() && i < validation_lines_.size(); ++i)
      if (s.validation.segments[i].phase > static_cast<int>(s.phases.size()))
        Error(validation_lines_[i],
              "validation.segment[" + std::to_string(i + 1) +
                  "].phase = " + std::to_string(s.validation.segments[i].phase) +
                  ": the scenario has " + std::to_string(s.phases.size()) + " phases");
    if (s.validation.ground_truth != "dataset") return;
    auto check = [&](const Segment& seg) {
      if (seg.truth.empty())
        Error(1, "validation.ground_truth = \"dataset\": " + seg.label +
                     " has no boxes of its own (only BDD100K records have)");
      else if (!seg.transform.Geometric().identity())
        Error(1,
              "validation.ground_truth = \"dataset\": " + seg.label +
                  ": a crop or flip would move the dataset's boxes; use ground_truth = \"oracle\"");
    };
    for (const auto& v : s.validation.segments) check(v.segment);
    if (s.validation.segments.empty())
      for (const auto& p : s.phases)
        for (const auto& seg : p.segments) check(seg);
    (void)root;
  }

  Result<Scenario> Finish(Scenario s) {
    if (errors_.empty()) return s;
    std::string all;
    for (const auto& e : errors_) all += (all.empty() ? "" : "\n") + e;
    return InvalidArgument(all);
  }

 private:
  std::string name_, base_dir_;
  std::vector<std::string> errors_;
  bool ground_truth_given_ = false;
  std::vector<int> validation_lines_;
};

}  // namespace

Result<Method> ParseMethod(const std::string& text) {
  Method m;
  m.name = text;
  std::string head = text;
  const std::size_t slash = text.find('/');
  if (slash != std::string::npos) head = text.substr(0, slash);
  const std::size_t colon = head.find(':');
  m.family = head.substr(0, colon);
  if (colon != std::string::npos) m.variant = head.substr(colon + 1);
  static const std::set<std::string> kBaselines = {"random", "periodic", "event", "density"};
  static const std::set<std::string> kVariants = {
      "paper", "value", "tntk-only", "mmd-only", "v1", "logdet", "gap", "head-gradient", "strata"};
  if (kBaselines.count(m.family)) {
    const bool detector = m.family == "event" || m.family == "density";
    if (slash != std::string::npos ||
        (colon != std::string::npos && !(detector && m.variant == "oracle")))
      return InvalidArgument("method '" + text + "': " + m.family +
                             (detector ? " takes only the variant oracle (the oracle's labels of "
                                         "every frame instead of the vehicle's head)"
                                       : " takes no variant or options"));
    return m;
  }
  if (m.family != "framescope")
    return InvalidArgument("method '" + text +
                           "': unknown (known: random, periodic, event, density, event:oracle, "
                           "density:oracle, "
                           "framescope:paper, framescope:value, framescope:tntk-only, "
                           "framescope:mmd-only, framescope:v1, framescope:logdet, framescope:gap, "
                           "framescope:head-gradient, framescope:strata)");
  if (!kVariants.count(m.variant))
    return InvalidArgument(
        "method '" + text +
        "': framescope needs a variant: paper, value, tntk-only, mmd-only, v1, logdet, gap, "
        "head-gradient or strata");
  // The options a variant takes, in the order its error lists them.
  static constexpr std::array<const char*, 24> kKeys = {
      "kappa",    "mu",        "window",       "stride",    "lambda",        "theta",
      "eps",      "beta",      "standardise",  "centre",    "settle",        "misfit",
      "features", "reference", "kappa_update", "diversity", "value_weight",  "objects",
      "changes",  "softrank",  "bandwidth",    "min_gap",   "ranked_replay", "reverse"};
  static const std::string kKeyList = [] {
    std::string list;
    for (std::size_t i = 0; i < kKeys.size(); ++i)
      list += std::string(i == 0 ? "" : i + 1 == kKeys.size() ? " or " : ", ") + kKeys[i];
    return list;
  }();
  std::size_t at = slash;
  while (at != std::string::npos) {
    const std::size_t next = text.find('/', at + 1);
    const std::string opt =
        text.substr(at + 1, next == std::string::npos ? std::string::npos : next - at - 1);
    const std::size_t eq = opt.find('=');
    const std::string key = opt.substr(0, eq);
    const bool known = std::find_if(kKeys.begin(), kKeys.end(),
                                    [&](const char* k) { return key == k; }) != kKeys.end();
    if (eq == std::string::npos || !known || eq + 1 >= opt.size())
      return InvalidArgument("method '" + text + "': option '" + opt +
                             "' must be key=value with key " + kKeyList);
    if (key == "ranked_replay" || key == "reverse") {
      // Not valuation keys: how the arm ranks what the scorer gives (arm.cpp).
      const std::string flag = opt.substr(eq + 1);
      if (flag != "0" && flag != "1")
        return InvalidArgument("method '" + text + "': " + key + " = " + flag +
                               (key == "reverse"
                                    ? ": must be 0 (rank by the value) or 1 (by the value negated)"
                                    : ": must be 0 (replay at random) or 1 (from the "
                                      "highest-valued)"));
      (key == "reverse" ? m.reversed : m.ranked_replay) = flag == "1";
    } else {
      m.overrides.emplace_back(key, opt.substr(eq + 1));
    }
    at = next;
  }
  return m;
}

Status Method::ApplyTo(config::Config& config, double rate, std::int64_t seed) const {
  config.selection.rate = rate;
  config.selection.seed = seed;
  // random as block-random: exactly the count every block policy selects,
  // so that no method gets more labels by chance.
  using config::Policy;
  const std::optional<Policy> baseline = config::ParseChoice<Policy>(family);
  config.selection.policy = family == "framescope" ? Policy::kBlockTopk
                            : family == "random"   ? Policy::kBlockRandom
                            : baseline             ? *baseline
                                                   : config.selection.policy;
  if (family != "framescope" && !baseline)
    return InvalidArgument("method '" + name + "': no selection policy is called '" + family + "'");
  auto& v = config.valuation;
  using config::Dynamics;
  if (variant == "value") v.dynamics = Dynamics::kValue;
  if (variant == "paper" || variant == "tntk-only" || variant == "mmd-only")
    v.dynamics = Dynamics::kPaper;
  if (const auto diversity = config::ParseChoice<config::Diversity>(variant)) {
    // logdet, gap, strata: paper's value, the picks by that
    // selection.diversity (selector.h). logdet is the daemon's default
    // since 2026-12-24 (so paper, unless the scenario's config names
    // another); gap the default before, kept so reports show old against new.
    v.dynamics = Dynamics::kPaper;
    config.selection.diversity = *diversity;
  }
  if (variant == "head-gradient") {
    // paper's value on the on-vehicle head's gradient (learning/head_gradient.h).
    v.dynamics = Dynamics::kPaper;
    v.kernel = config::KernelFeature::kHeadGradient;
    v.mmd.reference = config::MmdReferenceSource::kRolling;
  }
  if (variant == "v1") {
    // Release 1's valuation, to compare against (docs/valuation-notes.md):
    // raw features, kappa per frame, the first frames as the FL-MMD
    // reference, no temporal suppression, the picks best value first.
    v.dynamics = Dynamics::kPaper;
    config.selection.diversity = config::Diversity::kGap;
    v.features = config::FeatureScaling::kRaw;
    v.kappa_update = config::KappaUpdate::kFrame;
    v.mmd.reference = config::MmdReferenceSource::kFirst;
    config.selection.min_gap_frames = 0;
  }
  if (variant == "tntk-only") v.mu = 0;
  if (variant == "mmd-only") v.kappa = 0.0;
  for (const auto& [key, text] : overrides) {
    const std::string where = "method '" + name + "': " + key + " = " + text;
    if (key == "kappa" && text == "auto") {
      v.kappa.reset();
      continue;
    }
    // Choices, by the daemon's own names: one part of a variant swapped at
    // a time (say, release 1's raw features under today's value).
    const auto choice = [&]<typename E>(E& field) -> Status {
      const auto parsed = config::ParseChoice<E>(text);
      if (!parsed) return InvalidArgument(where + ": must be " + config::ChoiceList<E>());
      field = *parsed;
      return Status::Ok();
    };
    if (key == "features" || key == "reference" || key == "kappa_update" || key == "diversity") {
      FS_RETURN_IF_ERROR(key == "features"       ? choice(v.features)
                         : key == "reference"    ? choice(v.mmd.reference)
                         : key == "kappa_update" ? choice(v.kappa_update)
                                                 : choice(config.selection.diversity));
      continue;
    }
    char* end = nullptr;
    const double x = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != '\0' || !std::isfinite(x))
      return InvalidArgument(where + ": must be a number" + (key == "kappa" ? " or auto" : ""));
    // Bounded before the cast (a larger double does not convert); the
    // daemon's loader below checks each key's own range.
    if ((key == "window" || key == "stride" || key == "standardise" || key == "centre" ||
         key == "settle" || key == "min_gap") &&
        (x != std::floor(x) || std::abs(x) > 1e9))
      return InvalidArgument(where + ": must be an integer");
    if (key == "kappa") v.kappa = x;
    if (key == "mu") v.mu = x;
    if (key == "window") v.window = static_cast<std::int64_t>(x);
    if (key == "stride") v.stride = static_cast<std::int64_t>(x);
    if (key == "lambda") v.lambda = x;
    if (key == "theta") v.theta = x;
    if (key == "eps") v.eps = x;
    if (key == "beta") v.beta = x;
    if (key == "standardise") v.standardise_frames = static_cast<std::int64_t>(x);
    if (key == "centre") v.centre_frames = static_cast<std::int64_t>(x);
    if (key == "settle") v.settle_frames = static_cast<std::int64_t>(x);  // 0: before 2026-12-24
    if (key == "misfit") v.settle_misfit = x;
    if (key == "bandwidth") v.mmd.bandwidth_scale = x;
    if (key == "min_gap") config.selection.min_gap_frames = static_cast<std::int64_t>(x);
    if (key == "value_weight") config.selection.logdet_value_weight = x;
    if (key == "objects") config.selection.logdet_objects_weight = x;
    if (key == "changes") config.selection.logdet_changes_weight = x;
    if (key == "softrank") {  // sampling = "softrank" with this beta
      config.selection.sampling = config::Sampling::kSoftRank;
      config.selection.softrank_beta = x;
    }
  }
  // The daemon's own checks, through its own loader: a variant the daemon
  // would refuse is refused here, with the daemon's words. One exception:
  // the daemon wants a learning.head for head-gradient because a first
  // start would have no head to take a gradient of; here every arm starts
  // from the scenario's first head (prepared_scenario.h), trained before
  // any frame is valued, so that head stands in for learning.head.
  config::Config as_daemon = config;
  if (v.kernel == config::KernelFeature::kHeadGradient && as_daemon.learning.head.empty()) {
    as_daemon.learning.enabled = true;
    as_daemon.learning.head = "(the scenario's first head)";
  }
  auto checked = config::LoadString(config::ToToml(as_daemon), "-");
  if (!checked.ok()) {
    // "-:16: valuation.window = 4: ..." without the line of the generated text.
    std::string why = checked.status().message();
    const std::size_t colon = why.find(": ");
    if (why.rfind("-:", 0) == 0 && colon != std::string::npos) why = why.substr(colon + 2);
    return InvalidArgument("method '" + name + "': " + why);
  }
  return Status::Ok();
}

Result<Scenario> LoadScenarioString(const std::string& text, const std::string& display_name,
                                    const std::string& base_dir) {
  Parser parser(display_name, base_dir);
  Scenario s;
  try {
    const toml::table root = toml::parse(text, display_name);
    parser.OnlyKeys(root, "(top level)",
                    {"scenario", "source_domain", "validation", "oracle", "phase", "bdd100k"});
    parser.ReadScenario(root, s);
    parser.ReadSourceDomain(root, s);
    parser.ReadValidation(root, s);
    parser.ReadOracle(root, s);
    if (root["bdd100k"].as_table())
      parser.ReadBdd100k(root, s);
    else
      parser.ReadPhases(root, s);
    parser.CheckWhole(root, s);
  } catch (const toml::parse_error& e) {
    parser.SyntaxError(e);
  }
  return parser.Finish(std::move(s));
}

Result<Scenario> LoadScenario(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto text, ReadFile(path, "scenario file"));
  const std::string dir = std::filesystem::absolute(path).parent_path().string();
  auto s = LoadScenarioString(text, path, dir);
  if (s.ok()) s->path = path;
  return s;
}

}  // namespace framescope::scenario
