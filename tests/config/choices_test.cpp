// Every choice key's names parse to their enumerators and print back, in the
// order choices.h lists them, and a file that names them loads them.
#include "framescope/config/choices.h"

#include <gtest/gtest.h>

#include <string>

#include "framescope/config/config.h"

namespace framescope::config {
namespace {

template <typename E>
void ExpectRoundTrip() {
  const auto names = ChoiceNames<E>();
  ASSERT_FALSE(names.empty());
  for (std::size_t i = 0; i < names.size(); ++i) {
    const auto e = ParseChoice<E>(names[i]);
    ASSERT_TRUE(e.has_value()) << names[i];
    EXPECT_EQ(static_cast<std::size_t>(*e), i) << names[i];
    EXPECT_EQ(Name(*e), names[i]);
  }
  EXPECT_FALSE(ParseChoice<E>("").has_value());
  EXPECT_FALSE(ParseChoice<E>(std::string(names[0]) + " ").has_value());  // exact, no trimming
}

TEST(Choices, EveryNameRoundTrips) {
  ExpectRoundTrip<Pace>();
  ExpectRoundTrip<AtEnd>();
  ExpectRoundTrip<CaptureFormat>();
  ExpectRoundTrip<Dynamics>();
  ExpectRoundTrip<FeatureScaling>();
  ExpectRoundTrip<KernelFeature>();
  ExpectRoundTrip<KappaUpdate>();
  ExpectRoundTrip<MmdKernel>();
  ExpectRoundTrip<MmdReferenceSource>();
  ExpectRoundTrip<Policy>();
  ExpectRoundTrip<Diversity>();
  ExpectRoundTrip<LogLevel>();
}

TEST(Choices, TheEnumeratorsAreTheNamesInOrder) {
  EXPECT_EQ(Name(Pace::kMax), "max");
  EXPECT_EQ(Name(AtEnd::kLoop), "loop");
  EXPECT_EQ(Name(CaptureFormat::kNv12), "nv12");
  EXPECT_EQ(Name(Dynamics::kValue), "value");
  EXPECT_EQ(Name(FeatureScaling::kRaw), "raw");
  EXPECT_EQ(Name(KernelFeature::kHeadGradient), "head-gradient");
  EXPECT_EQ(Name(KappaUpdate::kFrame), "frame");
  EXPECT_EQ(Name(MmdKernel::kLinear), "linear");
  EXPECT_EQ(Name(MmdReferenceSource::kFirst), "first");
  EXPECT_EQ(Name(Policy::kBlockRandom), "block-random");
  EXPECT_EQ(Name(Policy::kDensity), "density");
  EXPECT_EQ(Name(Diversity::kStrata), "strata");
  EXPECT_EQ(Name(LogLevel::kDebug), "debug");
  EXPECT_EQ(ChoiceList<AtEnd>(), "\"exit\" | \"idle\" | \"loop\"");
}

TEST(Choices, AFileLoadsEveryChoiceAndPrintsItBack) {
  auto c = LoadString(
      "[camera]\npace = \"max\"\nat_end = \"loop\"\nformat = \"yuyv\"\n"
      "[valuation]\ndynamics = \"value\"\nfeatures = \"raw\"\nkappa_update = \"frame\"\n"
      "[valuation.mmd]\nkernel = \"linear\"\nreference = \"first\"\n"
      "[selection]\npolicy = \"periodic\"\ndiversity = \"logdet\"\n[log]\nlevel = \"debug\"\n",
      "framescope.toml");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->camera.pace, Pace::kMax);
  EXPECT_EQ(c->camera.at_end, AtEnd::kLoop);
  EXPECT_EQ(c->camera.format, CaptureFormat::kYuyv);
  EXPECT_EQ(c->valuation.dynamics, Dynamics::kValue);
  EXPECT_EQ(c->valuation.features, FeatureScaling::kRaw);
  EXPECT_EQ(c->valuation.kappa_update, KappaUpdate::kFrame);
  EXPECT_EQ(c->valuation.mmd.kernel, MmdKernel::kLinear);
  EXPECT_EQ(c->valuation.mmd.reference, MmdReferenceSource::kFirst);
  EXPECT_EQ(c->selection.policy, Policy::kPeriodic);
  EXPECT_EQ(c->selection.diversity, Diversity::kLogdet);
  EXPECT_EQ(c->log.level, LogLevel::kDebug);
  const std::string toml = ToToml(*c);
  for (const char* line :
       {"pace = \"max\"", "at_end = \"loop\"", "format = \"yuyv\"", "dynamics = \"value\"",
        "kernel = \"linear\"", "policy = \"periodic\"", "level = \"debug\""})
    EXPECT_NE(toml.find(line), std::string::npos) << line << " not in\n" << toml;
  auto again = LoadString(toml, "printed");
  ASSERT_TRUE(again.ok()) << again.status().message();
  EXPECT_TRUE(Diff(*c, *again).empty());
}

TEST(Choices, AWrongNameOrTypeNamesTheKeyAndTheChoices) {
  auto c = LoadString("[camera]\npace = \"fast\"\nat_end = 1\n", "framescope.toml");
  ASSERT_FALSE(c.ok());
  const std::string e = c.status().message();  // one line each, in the table's key order
  EXPECT_NE(
      e.find("framescope.toml:2: camera.pace = \"fast\": must be one of \"native\" | \"max\""),
      std::string::npos)
      << e;
  EXPECT_NE(e.find("framescope.toml:3: camera.at_end = 1: expected a string, got an integer"),
            std::string::npos)
      << e;
}

}  // namespace
}  // namespace framescope::config
