// Scenario files (evaluation/scenario.h): what a good file gives, and that
// every mistake is reported with its line and key, all at once.
#include "framescope/evaluation/scenario.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>

namespace {

using framescope::scenario::LoadScenarioString;
using framescope::scenario::ParseMethod;

// The config a method's options make of `base` (the arm's rate 0.1, seed
// 1); a refused method fails the test.
framescope::config::Config Applied(const std::string& method,
                                   framescope::config::Config base = {}) {
  auto parsed = ParseMethod(method);
  EXPECT_TRUE(parsed.ok()) << parsed.status().message();
  if (!parsed.ok()) return base;
  const auto applied = parsed->ApplyTo(base, 0.1, 1);
  EXPECT_TRUE(applied.ok()) << method << ": " << applied.message();
  return base;
}

// Why the daemon's checks refuse what a method makes of `base`; a method
// they accept gives "(accepted)", which no expected message contains.
std::string Refusal(const std::string& method, framescope::config::Config base = {}) {
  auto parsed = ParseMethod(method);
  if (!parsed.ok()) return parsed.status().message();
  const auto applied = parsed->ApplyTo(base, 0.1, 1);
  return applied.ok() ? "(accepted)" : applied.message();
}

constexpr const char* kGood = R"(
[scenario]
name = "dusk"
seeds = [1, 2]
rates = [0.1, 1.0]
methods = ["random", "density", "framescope:paper", "framescope:value/kappa=0.5/mu=2"]

[source_domain]
source = "file:footage/day.avi"
frames = [600, 795]
every = 2
steps = 50

[validation]
share = 0.25
chunk_frames = 10

[[phase]]
name = "day"
source = "file:/data/day.avi"
frames = [0, 600]

[[phase]]
source = "images:night"
transform = "gain:0.4,noise:8,crop:0/0/0.5/1"
)";

TEST(Scenario, AGoodFileGivesEveryField) {
  auto s = LoadScenarioString(kGood, "dusk.toml", "/base");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->name, "dusk");
  EXPECT_EQ(s->seeds, (std::vector<std::int64_t>{1, 2}));
  EXPECT_EQ(s->rates, (std::vector<double>{0.1, 1.0}));
  ASSERT_EQ(s->methods.size(), 4u);
  EXPECT_EQ(s->methods[3].family, "framescope");
  EXPECT_EQ(s->methods[3].variant, "value");
  ASSERT_EQ(s->methods[3].overrides.size(), 2u);
  EXPECT_EQ(s->methods[3].overrides[1].first, "mu");
  ASSERT_EQ(s->source_domain.segments.size(), 1u);
  EXPECT_EQ(s->source_domain.segments[0].source, "file:/base/footage/day.avi");
  EXPECT_EQ(s->source_domain.segments[0].frames.first, 600);
  EXPECT_EQ(s->source_domain.every, 2);
  EXPECT_EQ(s->validation.share, 0.25);
  EXPECT_EQ(s->validation.chunk_frames, 10);
  EXPECT_EQ(s->validation.ground_truth, "oracle");
  EXPECT_TRUE(s->oracle.url.empty());
  ASSERT_EQ(s->phases.size(), 2u);
  EXPECT_EQ(s->phases[0].name, "day");
  EXPECT_EQ(s->phases[1].name, "phase 2");
  EXPECT_EQ(s->phases[1].segments[0].source, "images:/base/night");
  EXPECT_EQ(s->phases[1].segments[0].frames.end, -1);
  EXPECT_EQ(s->phases[1].segments[0].label, "night 0-end gain:0.4,noise:8,crop:0/0/0.5/1");
  EXPECT_FALSE(s->phases[1].segments[0].transform.identity());
}

TEST(Scenario, MethodsSetTheDaemonsKeys) {
  framescope::config::Config c;
  ASSERT_TRUE(ParseMethod("framescope:mmd-only").value().ApplyTo(c, 0.05, 7).ok());
  EXPECT_EQ(c.selection.policy, framescope::config::Policy::kBlockTopk);
  EXPECT_EQ(c.selection.rate, 0.05);
  EXPECT_EQ(c.selection.seed, 7);
  ASSERT_TRUE(c.valuation.kappa.has_value());
  EXPECT_EQ(*c.valuation.kappa, 0.0);
  framescope::config::Config t;
  ASSERT_TRUE(ParseMethod("framescope:tntk-only").value().ApplyTo(t, 0.1, 1).ok());
  EXPECT_EQ(t.valuation.mu, 0.0);
  EXPECT_FALSE(t.valuation.kappa.has_value());
  framescope::config::Config v;
  ASSERT_TRUE(ParseMethod("framescope:value/kappa=auto/window=7").value().ApplyTo(v, 0.1, 1).ok());
  EXPECT_EQ(v.valuation.dynamics, framescope::config::Dynamics::kValue);
  EXPECT_EQ(v.valuation.window, 7);
  framescope::config::Config e;
  ASSERT_TRUE(ParseMethod("event").value().ApplyTo(e, 0.2, 1).ok());
  EXPECT_EQ(e.selection.policy, framescope::config::Policy::kEvent);
  // The daemon's own check refuses an even window, in its words.
  EXPECT_NE(Refusal("framescope:paper/window=4").find("valuation.window = 4"), std::string::npos)
      << Refusal("framescope:paper/window=4");
  // settle=0 is the valuation before settling (2026-12-24); a huge count is
  // refused before it is converted.
  EXPECT_EQ(Applied("framescope:paper/settle=0").valuation.settle_frames, 0);
  EXPECT_EQ(framescope::config::Config{}.valuation.settle_frames, 128);
  // standardise sets the span of the kernel features' running statistics;
  // the daemon's range check (>= 2) holds for it.
  EXPECT_EQ(Applied("framescope:paper/standardise=64").valuation.standardise_frames, 64);
  EXPECT_EQ(framescope::config::Config{}.valuation.standardise_frames, 1024);
  const std::string one = Refusal("framescope:paper/standardise=1");
  EXPECT_NE(one.find("valuation.standardise_frames = 1"), std::string::npos) << one;
  // centre sets the span of the running mean alone; 1 is refused by the
  // daemon's check, 0 means "the same as standardise".
  const auto ce = Applied("framescope:paper/centre=64");
  EXPECT_EQ(ce.valuation.centre_frames, 64);
  EXPECT_EQ(ce.valuation.standardise_frames, 1024);
  EXPECT_EQ(framescope::config::Config{}.valuation.centre_frames, 0);
  const std::string centre_one = Refusal("framescope:paper/centre=1");
  EXPECT_NE(centre_one.find("valuation.centre_frames = 1"), std::string::npos) << centre_one;
  // value_weight sets logdet's weight of the value; the daemon's range
  // check ([0, 100]) holds for it.
  EXPECT_EQ(Applied("framescope:paper/value_weight=0").selection.logdet_value_weight, 0.0);
  EXPECT_EQ(framescope::config::Config{}.selection.logdet_value_weight, 1.0);
  const std::string negative = Refusal("framescope:paper/value_weight=-1");
  EXPECT_NE(negative.find("selection.logdet_value_weight = -1"), std::string::npos) << negative;
  // objects and changes weigh the head's view in logdet's quality; off by
  // default, within the daemon's range.
  const auto seen = Applied("framescope:paper/objects=0.5/changes=2");
  EXPECT_EQ(seen.selection.logdet_objects_weight, 0.5);
  EXPECT_EQ(seen.selection.logdet_changes_weight, 2.0);
  EXPECT_EQ(framescope::config::Config{}.selection.logdet_objects_weight, 0.0);
  EXPECT_EQ(framescope::config::Config{}.selection.logdet_changes_weight, 0.0);
  const std::string many = Refusal("framescope:paper/changes=101");
  EXPECT_NE(many.find("selection.logdet_changes_weight = 101"), std::string::npos) << many;
  // softrank samples the block with that beta; greedy is the default, and
  // the daemon's range ((0, 100]) holds for beta.
  const auto soft = Applied("framescope:paper/softrank=2");
  EXPECT_EQ(soft.selection.sampling, framescope::config::Sampling::kSoftRank);
  EXPECT_EQ(soft.selection.softrank_beta, 2.0);
  EXPECT_EQ(framescope::config::Config{}.selection.sampling, framescope::config::Sampling::kGreedy);
  const std::string flat = Refusal("framescope:paper/softrank=0");
  EXPECT_NE(flat.find("selection.softrank_beta = 0"), std::string::npos) << flat;
  // bandwidth scales FL-MMD's median-heuristic sigma, within the daemon's range.
  EXPECT_EQ(Applied("framescope:paper/bandwidth=0.5").valuation.mmd.bandwidth_scale, 0.5);
  EXPECT_EQ(framescope::config::Config{}.valuation.mmd.bandwidth_scale, 1.0);
  const std::string narrow = Refusal("framescope:paper/bandwidth=0.001");
  EXPECT_NE(narrow.find("valuation.mmd.bandwidth_scale = 0.001"), std::string::npos) << narrow;
  // head-gradient runs without a learning.head: every arm starts from the
  // scenario's first head. The arm's config keeps learning.head as it was,
  // and the daemon's other condition (no profile) still holds.
  framescope::config::Config hg;
  ASSERT_TRUE(hg.learning.head.empty());
  auto gradient = ParseMethod("framescope:head-gradient").value().ApplyTo(hg, 0.1, 1);
  ASSERT_TRUE(gradient.ok()) << gradient.message();
  EXPECT_EQ(hg.valuation.kernel, framescope::config::KernelFeature::kHeadGradient);
  EXPECT_TRUE(hg.learning.head.empty());
  framescope::config::Config hp;
  hp.valuation.mmd.profile = "/var/lib/framescope/profile.bin";
  const std::string profiled = Refusal("framescope:head-gradient", hp);
  EXPECT_NE(profiled.find("no valuation.mmd.profile"), std::string::npos) << profiled;
  // Choices by the daemon's names swap one part of a variant: release 1's
  // raw features under today's value, or v1 with today's diversity.
  const auto raw = Applied("framescope:paper/features=raw/min_gap=0");
  EXPECT_EQ(raw.valuation.features, framescope::config::FeatureScaling::kRaw);
  EXPECT_EQ(raw.selection.min_gap_frames, 0);
  EXPECT_EQ(Applied("framescope:paper/misfit=2").valuation.settle_misfit, 2.0);
  EXPECT_EQ(framescope::config::Config{}.valuation.settle_misfit, 0.0);
  const std::string low = Refusal("framescope:paper/misfit=0.5");
  EXPECT_NE(low.find("valuation.settle_misfit = 0.5"), std::string::npos) << low;
  EXPECT_EQ(raw.valuation.mmd.reference, framescope::config::MmdReferenceSource::kRolling);
  const auto v1 = Applied("framescope:v1/diversity=logdet/reference=rolling/kappa_update=block");
  EXPECT_EQ(v1.selection.diversity, framescope::config::Diversity::kLogdet);
  EXPECT_EQ(v1.valuation.mmd.reference, framescope::config::MmdReferenceSource::kRolling);
  EXPECT_EQ(v1.valuation.kappa_update, framescope::config::KappaUpdate::kBlock);
  EXPECT_EQ(v1.valuation.features, framescope::config::FeatureScaling::kRaw);
  const std::string rawish = Refusal("framescope:paper/features=rawish");
  EXPECT_NE(rawish.find("features = rawish: must be \"standardised\" | \"raw\""), std::string::npos)
      << rawish;
  const std::string gap = Refusal("framescope:paper/min_gap=1.5");
  EXPECT_NE(gap.find("min_gap = 1.5: must be an integer"), std::string::npos) << gap;
  // An unknown option names every known one.
  auto unknown = ParseMethod("framescope:paper/standardize=64");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(
      unknown.status().message().find(
          "option 'standardize=64' must be key=value with key kappa, mu, window, stride, "
          "lambda, theta, eps, beta, standardise, centre, settle, misfit, features, reference, "
          "kappa_update, diversity, value_weight, objects, changes, softrank, bandwidth, min_gap, "
          "ranked_replay or reverse"),
      std::string::npos)
      << unknown.status().message();
  const std::string huge = Refusal("framescope:paper/settle=1e30");
  EXPECT_NE(huge.find("settle = 1e30: must be an integer"), std::string::npos) << huge;
  // ranked_replay=0: the arm replays at random, and changes no config key.
  EXPECT_TRUE(ParseMethod("framescope:paper").value().ranked_replay);
  auto unranked = ParseMethod("framescope:paper/ranked_replay=0");
  ASSERT_TRUE(unranked.ok()) << unranked.status().message();
  EXPECT_FALSE(unranked->ranked_replay);
  EXPECT_TRUE(unranked->overrides.empty());
  framescope::config::Config r, d;
  ASSERT_TRUE(unranked->ApplyTo(r, 0.1, 1).ok());
  ASSERT_TRUE(ParseMethod("framescope:paper").value().ApplyTo(d, 0.1, 1).ok());
  EXPECT_EQ(framescope::config::ToToml(r), framescope::config::ToToml(d));
  auto half = ParseMethod("framescope:paper/ranked_replay=0.5");
  ASSERT_FALSE(half.ok());
  EXPECT_NE(half.status().message().find("ranked_replay = 0.5: must be 0"), std::string::npos)
      << half.status().message();
  // reverse=1: the arm ranks by the value negated, and changes no config key.
  EXPECT_FALSE(ParseMethod("framescope:paper").value().reversed);
  auto reversed = ParseMethod("framescope:paper/reverse=1/ranked_replay=0");
  ASSERT_TRUE(reversed.ok()) << reversed.status().message();
  EXPECT_TRUE(reversed->reversed);
  EXPECT_FALSE(reversed->ranked_replay);
  EXPECT_TRUE(reversed->overrides.empty());
  framescope::config::Config rv;
  ASSERT_TRUE(reversed->ApplyTo(rv, 0.1, 1).ok());
  EXPECT_EQ(framescope::config::ToToml(rv), framescope::config::ToToml(d));
  auto minus = ParseMethod("framescope:paper/reverse=-1");
  ASSERT_FALSE(minus.ok());
  EXPECT_NE(minus.status().message().find("reverse = -1: must be 0 (rank by the value) or 1"),
            std::string::npos)
      << minus.status().message();
  // paper takes the daemon's diversity (logdet since 2026-12-24); gap and
  // v1 take the picks best value first, as the default before did.
  using framescope::config::Diversity;
  EXPECT_EQ(d.selection.diversity, Diversity::kLogdet);
  for (const char* name : {"framescope:gap", "framescope:v1"}) {
    framescope::config::Config g;
    ASSERT_TRUE(ParseMethod(name).value().ApplyTo(g, 0.1, 1).ok()) << name;
    EXPECT_EQ(g.selection.diversity, Diversity::kGap) << name;
    EXPECT_EQ(g.valuation.dynamics, framescope::config::Dynamics::kPaper) << name;
  }
  framescope::config::Config gl;
  gl.selection.diversity = Diversity::kGap;  // a scenario's config may name gap
  ASSERT_TRUE(ParseMethod("framescope:logdet").value().ApplyTo(gl, 0.1, 1).ok());
  EXPECT_EQ(gl.selection.diversity, Diversity::kLogdet);
}

TEST(Scenario, EveryMistakeIsReportedWithItsLineAndKey) {
  const char* bad = R"([scenario]
name = "two words"
seeds = [1, 1]
rates = [0.1, 1.5]
methods = ["random", "framescope", "framescope:paper/kapa=1", "magic", "framescope:paper/window=4"]
colour = "red"

[source_domain]
frames = [10, 5]

[validation]
share = 1.0
ground_truth = "humans"

[[phase]]
source = "v4l2:/dev/video0"
transform = "gama:2"
)";
  auto s = LoadScenarioString(bad, "bad.toml", "/base");
  ASSERT_FALSE(s.ok());
  const std::string m = s.status().message();
  for (const char* part : {
           "bad.toml:2: scenario.name = \"two words\": must be a non-empty word",
           "bad.toml:3: scenario.seeds = [1, 1]: must be a non-empty array of distinct",
           "bad.toml:4: scenario.rates",
           "in (0, 1]",
           "bad.toml:5: scenario.methods[1] = \"framescope\": method 'framescope': framescope "
           "needs a variant",
           "scenario.methods[2] = \"framescope:paper/kapa=1\": method",
           "option 'kapa=1' must be key=value",
           "scenario.methods[3] = \"magic\": method 'magic': unknown",
           "scenario.methods[4]",
           "valuation.window = 4",
           "bad.toml:6: scenario.colour: unknown key",
           "source_domain.source: missing",
           "bad.toml:9: source_domain.frames = [10, 5]: must be [first, end]",
           "bad.toml:12: validation.share = 1.0: must be a number in (0, 1)",
           "bad.toml:13: validation.ground_truth = \"humans\"",
           "bad.toml:16: phase[1].source = \"v4l2:/dev/video0\": must be \"file:PATH\"",
           "bad.toml:17: phase[1].transform = \"gama:2\": transform 'gama:2'",
       })
    EXPECT_NE(m.find(part), std::string::npos) << "missing: " << part << "\nin:\n" << m;
  auto syntax = LoadScenarioString("[scenario\nname = 1", "s.toml", "/");
  ASSERT_FALSE(syntax.ok());
  EXPECT_EQ(syntax.status().message().rfind("s.toml:1: ", 0), 0u) << syntax.status().message();
  auto empty = LoadScenarioString("", "e.toml", "/");
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message().find("[scenario]: missing"), std::string::npos);
  EXPECT_NE(empty.status().message().find("[[phase]]: at least one phase"), std::string::npos);
}

// Every shipped scenario (scenario/shipped/, what `tools/dev eval` runs and
// the package installs) loads, with its daemon config, and its footage is
// there; the moving-camera one reads its own config and footage. So does
// every experiment (scenario/experiments/: a shipped scenario's frames with
// other methods), and each is a shipped scenario's frames: the same name
// and phases.
TEST(Scenario, EveryShippedScenarioLoads) {
  std::map<std::string, framescope::scenario::Scenario> shipped;
  for (const char* folder : {"shipped", "experiments"}) {
    const std::filesystem::path dir = std::string(FRAMESCOPE_SOURCE_DIR) + "/scenario/" + folder;
    int count = 0;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (entry.path().extension() != ".toml") continue;
      ++count;
      auto sc = framescope::scenario::LoadScenario(entry.path().string());
      ASSERT_TRUE(sc.ok()) << sc.status().message();
      EXPECT_FALSE(sc->phases.empty()) << entry.path();
      for (const auto& phase : sc->phases)
        for (const auto& segment : phase.segments) {
          const std::string& source = segment.source;
          ASSERT_EQ(source.rfind("file:", 0), 0u) << source;
          EXPECT_TRUE(std::filesystem::exists(source.substr(5))) << entry.path() << ": " << source;
        }
      if (sc->name == "highway" || sc->name == "highway-weather") {
        EXPECT_EQ(sc->config.learning.head, "centernet-head");
        EXPECT_EQ(sc->config.learning.classes, std::vector<std::int64_t>{2});
      }
      if (std::string(folder) == "shipped") {
        shipped.emplace(sc->name, *sc);
        continue;
      }
      EXPECT_EQ(entry.path().stem().string(), sc->name) << "named after the shipped one";
      ASSERT_TRUE(shipped.count(sc->name)) << entry.path() << ": no shipped scenario " << sc->name;
      const auto& same = shipped.at(sc->name);
      ASSERT_EQ(sc->phases.size(), same.phases.size()) << entry.path();
      for (std::size_t p = 0; p < sc->phases.size(); ++p) {
        EXPECT_EQ(sc->phases[p].name, same.phases[p].name) << entry.path();
        ASSERT_EQ(sc->phases[p].segments.size(), same.phases[p].segments.size()) << entry.path();
        for (std::size_t k = 0; k < sc->phases[p].segments.size(); ++k)
          EXPECT_EQ(sc->phases[p].segments[k].label, same.phases[p].segments[k].label)
              << entry.path() << ": phase " << p + 1;
      }
      EXPECT_EQ(sc->seeds, same.seeds) << entry.path();
      EXPECT_EQ(sc->rates, same.rates) << entry.path();
      EXPECT_EQ(framescope::config::ToToml(sc->config), framescope::config::ToToml(same.config))
          << entry.path() << ": the same daemon config";
    }
    EXPECT_EQ(count, 5) << folder;
  }
}

}  // namespace
