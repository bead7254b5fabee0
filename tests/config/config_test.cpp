#include "framescope/config/config.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>

namespace framescope::config {
namespace {

Result<Config> Load(const std::string& toml) {
  return LoadString(toml, "framescope.toml");
}

std::string ErrorOf(const std::string& toml) {
  auto r = Load(toml);
  EXPECT_FALSE(r.ok()) << "accepted:\n" << toml;
  return r.ok() ? "" : r.status().message();
}

TEST(Config, EmptyFileGivesTheDocumentedDefaults) {
  auto c = Load("");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->valuation.window, 5);
  EXPECT_EQ(c->EffectiveStride(), 2);
  EXPECT_DOUBLE_EQ(c->valuation.lambda, 0.8);
  EXPECT_DOUBLE_EQ(c->valuation.theta, 0.1);
  EXPECT_DOUBLE_EQ(c->valuation.eps, 1e-3);
  EXPECT_FALSE(c->valuation.kappa.has_value());  // "auto"
  EXPECT_EQ(c->selection.policy, config::Policy::kBlockTopk);
  EXPECT_EQ(c->valuation.mmd.reservoir, 256);
}

TEST(Config, ErrorNamesFileLineKeyAndExpectation) {
  EXPECT_EQ(ErrorOf("[valuation]\n\nwindow = 1\n"),
            "framescope.toml:3: valuation.window = 1: must be an odd integer >= 3 (at most 63)");
  EXPECT_EQ(ErrorOf("[valuation]\nwindow = 4\n"),
            "framescope.toml:2: valuation.window = 4: must be an odd integer >= 3 (at most 63)");
}

TEST(Config, WrongTypeSaysWhatWasExpected) {
  EXPECT_EQ(ErrorOf("[valuation]\nwindow = \"five\"\n"),
            "framescope.toml:2: valuation.window = \"five\": expected an integer, got a string");
  EXPECT_EQ(ErrorOf("[camera]\nfps = true\n"),
            "framescope.toml:2: camera.fps = true: expected a number, got a boolean");
  EXPECT_EQ(ErrorOf("valuation = 3\n"),
            "framescope.toml:1: valuation: expected a table [valuation], got an integer");
}

TEST(Config, ByteSizesTakeUnits) {
  const std::pair<const char*, std::int64_t> cases[] = {
      {"\"1 GiB\"", 1LL << 30},   {"\"500 MB\"", 500000000}, {"\"1.5 kB\"", 1500},
      {"\"2MiB\"", 2 << 20},      {"\"3 gb\"", 3000000000},  {"\" 7340032 \"", 7340032},
      {"\"1048576 B\"", 1 << 20}, {"2097152", 2 << 20},      {"\"0.5 TiB\"", 1LL << 39},
  };
  for (const auto& [text, bytes] : cases) {
    auto c = Load(std::string("[selection]\nuplink_bytes_per_hour = ") + text + "\n");
    ASSERT_TRUE(c.ok()) << text << ": " << c.status().message();
    EXPECT_EQ(c->selection.uplink_bytes_per_hour, bytes) << text;
  }
  auto c = Load("[store]\nquota_bytes = \"64 MiB\"\n");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->store.quota_bytes, 64 << 20);

  const std::string expected =
      ": expected a byte size: an integer number of bytes or a string such as \"1 GiB\" or "
      "\"500 MB\" (kB, MB, GB, TB: powers of 1000; KiB, MiB, GiB, TiB: of 1024)";
  for (const char* bad : {"\"1 G\"", "\"GiB\"", "\"-1 MiB\"", "\"1 GiB extra\"", "\"\"", "true",
                          "\"1e400 B\"", "\"9000 PiB\""})
    EXPECT_EQ(ErrorOf(std::string("[store]\nquota_bytes = ") + bad + "\n"),
              std::string("framescope.toml:2: store.quota_bytes = ") + bad + expected)
        << bad;
  // In range once parsed: the key's own constraint still applies.
  EXPECT_EQ(
      ErrorOf("[store]\nquota_bytes = \"1 kB\"\n"),
      "framescope.toml:2: store.quota_bytes = 1000: out of range [1048576, 1125899906842624]");
  // The trainer never runs at the daemon's own priority, nor above it.
  EXPECT_EQ(ErrorOf("[learning]\nnice = 0\n"),
            "framescope.toml:2: learning.nice = 0: out of range [1, 19]");
  // Only byte keys take units.
  EXPECT_EQ(ErrorOf("[valuation]\nwindow = \"5 B\"\n"),
            "framescope.toml:2: valuation.window = \"5 B\": expected an integer, got a string");
}

// Numbers that would leave the pipeline running but inert (every value
// non-finite or every frame degenerate, so nothing is ever selected) are
// refused at load with file:line (issue 21), and the sane ones still load.
TEST(Config, NumbersThatMakeThePipelineInertAreRefused) {
  const std::pair<const char*, const char*> bad[] = {
      {"[valuation.backbone]\nmean = [nan, nan, nan]\n",
       "framescope.toml:2: valuation.backbone.mean"},
      {"[valuation.backbone]\nmean = [0.0, 1e308, 0.0]\n",
       "framescope.toml:2: valuation.backbone.mean"},
      {"[valuation.backbone]\nscale = 1e308\n", "framescope.toml:2: valuation.backbone.scale"},
      {"[valuation]\nkappa = 1e308\n", "framescope.toml:2: valuation.kappa"},
      {"[valuation]\nmu = -1e300\n", "framescope.toml:2: valuation.mu"},
      {"[valuation]\neps = 1e-300\n", "framescope.toml:2: valuation.eps"},
      {"[valuation]\nbeta = inf\n", "framescope.toml:2: valuation.beta"},
      {"[valuation]\ntheta = 1e300\n", "framescope.toml:2: valuation.theta"},
  };
  for (const auto& [toml, where] : bad) {
    const std::string e = ErrorOf(toml);
    EXPECT_EQ(e.rfind(where, 0), 0u) << toml << " -> " << e;
    EXPECT_NE(e.find("must be"), std::string::npos) << e;
  }
  auto ok = Load(
      "[valuation]\nkappa = 0.0003\nmu = -2.0\n[valuation.backbone]\nmean = [123.7, 116.3, "
      "103.5]\nscale = 0.017\n");
  EXPECT_TRUE(ok.ok()) << ok.status().message();
}

TEST(Config, RetentionMarksAreOrdered) {
  EXPECT_EQ(ErrorOf("[store]\nretain_high_water = 0.5\nretain_low_water = 0.6\n"),
            "framescope.toml:3: store.retain_low_water = 0.6: must be in (0, "
            "store.retain_high_water = 0.500000)");
  EXPECT_EQ(ErrorOf("[store]\nretain_learning_share = 1.5\n"),
            "framescope.toml:2: store.retain_learning_share = 1.5: must be in [0, 1]");
  auto c = Load("");
  ASSERT_TRUE(c.ok());
  EXPECT_LT(c->store.retain_low_water, c->store.retain_high_water);
  EXPECT_LE(c->store.retain_high_water, 1.0);
}

TEST(Config, UnknownKeysSuggestTheClosestOne) {
  EXPECT_EQ(ErrorOf("[valuation]\nwindw = 5\n"),
            "framescope.toml:2: unknown key 'valuation.windw' (did you mean 'valuation.window'?)");
  // The right key under the wrong section.
  EXPECT_EQ(ErrorOf("[camera]\nwindow = 5\n"),
            "framescope.toml:2: unknown key 'camera.window' (did you mean 'valuation.window'?)");
  EXPECT_EQ(ErrorOf("[nonsense]\nfoo = 1\n"), "framescope.toml:1: unknown section [nonsense]");
}

TEST(Config, SyntaxErrorsCarryTheLine) {
  std::string e = ErrorOf("[camera]\nfps = = 3\n");
  EXPECT_EQ(e.rfind("framescope.toml:2: ", 0), 0u) << e;
}

TEST(Config, EveryProblemIsReportedNotJustTheFirst) {
  std::string e =
      ErrorOf("[valuation]\nwindow = 2\nlambda = 1.5\n[selection]\npolicy = \"best\"\n");
  EXPECT_NE(e.find("framescope.toml:2: valuation.window = 2"), std::string::npos) << e;
  EXPECT_NE(e.find("framescope.toml:3: valuation.lambda = 1.5: must be in (0, 1]"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("framescope.toml:5: selection.policy = \"best\": must be one of"),
            std::string::npos)
      << e;
}

TEST(Config, CrossKeyConstraintNamesBothKeys) {
  EXPECT_EQ(ErrorOf("[valuation]\nwindow = 5\nstride = 7\n"),
            "framescope.toml:3: valuation.stride = 7: must be 0 or in [1, valuation.window = 5] (a "
            "larger "
            "stride leaves frames outside every window)");
}

TEST(Config, TheHeadGradientKernelNeedsAHeadAndARollingReference) {
  EXPECT_EQ(ErrorOf("[valuation]\nkernel = \"head-gradient\"\n"),
            "framescope.toml:2: valuation.kernel = \"head-gradient\": \"head-gradient\" needs "
            "learning.enabled = true and a learning.head");
  const std::string with_head = "[learning]\nhead = \"centernet-head\"\n";
  EXPECT_EQ(ErrorOf(with_head + "[valuation]\nkernel = \"head-gradient\"\n[valuation.mmd]\n"
                                "reference = \"first\"\n"),
            "framescope.toml:4: valuation.kernel = \"head-gradient\": \"head-gradient\" needs "
            "valuation.mmd.reference = \"rolling\" and no valuation.mmd.profile");
  EXPECT_NE(ErrorOf("[valuation]\nkernel = \"gradient\"\n").find("must be one of"),
            std::string::npos);
  auto c = Load(with_head + "[valuation]\nkernel = \"head-gradient\"\n");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->valuation.kernel, config::KernelFeature::kHeadGradient);
  EXPECT_EQ(Load("")->valuation.kernel, config::KernelFeature::kPooled);
}

TEST(Config, AClientCertificateNeedsItsKey) {
  EXPECT_EQ(ErrorOf("[oracle]\nclient_cert = \"/etc/framescope/vehicle.pem\"\n"),
            "framescope.toml:2: oracle.client_cert = \"/etc/framescope/vehicle.pem\": "
            "oracle.client_cert and oracle.client_key go together");
}

TEST(Config, KappaIsAutoOrAPositiveNumber) {
  auto a = Load("[valuation]\nkappa = \"auto\"\n");
  ASSERT_TRUE(a.ok());
  EXPECT_FALSE(a->valuation.kappa.has_value());
  auto n = Load("[valuation]\nkappa = 2\n");
  ASSERT_TRUE(n.ok());
  EXPECT_DOUBLE_EQ(*n->valuation.kappa, 2.0);
  auto zero = Load("[valuation]\nkappa = 0\n");  // FL-MMD alone (framescope:mmd-only)
  ASSERT_TRUE(zero.ok());
  EXPECT_EQ(*zero->valuation.kappa, 0.0);
  EXPECT_NE(ErrorOf("[valuation]\nkappa = -1.0\n")
                .find("must be \"auto\" or a finite number in [0, 1e+06]"),
            std::string::npos);
  EXPECT_NE(ErrorOf("[valuation]\nkappa = \"big\"\n").find("expected \"auto\" or a number"),
            std::string::npos);
}

TEST(Config, NestedSectionsAndArrays) {
  auto c = Load(
      "[valuation.backbone]\nmean = [1, 2.5, 3]\n[valuation.mmd]\nkernel = \"rff\"\n"
      "[learning]\nclasses = [0, 1, 2]\n");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->valuation.backbone.mean, (std::vector<double>{1, 2.5, 3}));
  EXPECT_EQ(c->valuation.mmd.kernel, config::MmdKernel::kRff);
  EXPECT_EQ(c->learning.classes, (std::vector<std::int64_t>{0, 1, 2}));
  EXPECT_NE(ErrorOf("[valuation.backbone]\nmean = [1, 2]\n")
                .find("must be an array of 3 finite numbers in [-1000, 1000]"),
            std::string::npos);
  EXPECT_NE(ErrorOf("[learning]\nclasses = [0, \"car\"]\n").find("expected an array of integers"),
            std::string::npos);
}

TEST(Config, MissingFileIsAClearError) {
  auto r = LoadFile("/nonexistent/framescope.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(),
            "cannot read config file '/nonexistent/framescope.toml': No such file or directory");
}

TEST(Config, EffectiveConfigRoundTrips) {
  auto c = Load(
      "[valuation]\nwindow = 7\nkappa = 0.25\n[camera]\nsource = \"images:/tmp/x \\\"y\\\"\"\n");
  ASSERT_TRUE(c.ok()) << c.status().message();
  std::string text = ToToml(*c);
  auto again = Load(text);
  ASSERT_TRUE(again.ok()) << again.status().message() << "\n" << text;
  EXPECT_EQ(ToToml(*again), text);
  EXPECT_EQ(again->valuation.window, 7);
  EXPECT_EQ(again->camera.source, "images:/tmp/x \"y\"");
}

// The shipped, commented default file and the schema must agree: it loads,
// it holds exactly the defaults, and it shows every key.
TEST(Config, ShippedDefaultFileMatchesTheSchema) {
  const std::string path = std::string(FRAMESCOPE_SOURCE_DIR) + "/packaging/framescope.toml";
  auto c = LoadFile(path);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(ToToml(*c), ToToml(Config{}));
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  std::set<std::string> sections;
  for (const KeyDoc& k : Schema()) {
    std::string section = k.path.substr(0, k.path.rfind('.'));
    std::string key = k.path.substr(k.path.rfind('.') + 1);
    EXPECT_NE(text.str().find("\n" + key + " = "), std::string::npos) << k.path << " not shown";
    EXPECT_NE(text.str().find("[" + section + "]"), std::string::npos) << section;
    EXPECT_FALSE(k.doc.empty()) << k.path;
  }
}

}  // namespace
}  // namespace framescope::config
