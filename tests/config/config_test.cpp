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
  EXPECT_EQ(c->selection.policy, "block-topk");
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
  EXPECT_NE(ErrorOf("[valuation]\nkappa = -1.0\n").find("must be \"auto\" or a number >= 0"),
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
  EXPECT_EQ(c->valuation.mmd.kernel, "rff");
  EXPECT_EQ(c->learning.classes, (std::vector<std::int64_t>{0, 1, 2}));
  EXPECT_NE(ErrorOf("[valuation.backbone]\nmean = [1, 2]\n").find("must be an array of 3 numbers"),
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
