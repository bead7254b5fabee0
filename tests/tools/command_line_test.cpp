// Every program's command line in one style (base/command_line.h): --help
// and --version on stdout with exit 0, a usage error on stderr that starts
// with the program's name, with exit 2.
#include <gtest/gtest.h>

#include <string>

#include "../support/process.h"

namespace {

struct Program {
  const char* name;
  const char* path;
  int usage_exit;
};

const Program kPrograms[] = {
    {"framescoped", FRAMESCOPED, 2},
    {"framescopectl", FRAMESCOPECTL, 2},
    {"framescope-eval", FRAMESCOPE_EVAL, 2},
    {"framescope-train", FRAMESCOPE_TRAIN, 2},
    {"framescope-oracle", FRAMESCOPE_ORACLE, 2},
    {"framescope-oracle-load", FRAMESCOPE_ORACLE_LOAD, 2},
};

framescope::testing::Ran Invoke(const Program& p, const std::string& args) {
  return framescope::testing::RunShell(std::string(p.path) + " " + args, ::testing::TempDir());
}

TEST(CommandLine, VersionPrintsTheNameAndTheVersion) {
  for (const Program& p : kPrograms) {
    const auto r = Invoke(p, "--version");
    EXPECT_EQ(r.exit_code, 0) << p.name << ": " << r.err;
    EXPECT_EQ(r.out, std::string(p.name) + " " + FRAMESCOPE_VERSION + "\n") << p.name;
  }
}

TEST(CommandLine, HelpGoesToStdoutAndExitsZero) {
  for (const Program& p : kPrograms) {
    const auto r = Invoke(p, "--help");
    EXPECT_EQ(r.exit_code, 0) << p.name << ": " << r.err;
    EXPECT_NE(r.out.find("--version"), std::string::npos) << p.name << ":\n" << r.out;
    EXPECT_TRUE(r.err.empty()) << p.name << ": " << r.err;
  }
  // Each of framescope-eval's and framescopectl's commands has its own.
  for (const char* command : {"score", "profile build", "bootstrap", "run", "merge", "report"}) {
    const auto r = Invoke(kPrograms[2], std::string(command) + " --help");
    EXPECT_EQ(r.exit_code, 0) << command << ": " << r.err;
    EXPECT_NE(r.out.find("framescope-eval " + std::string(command)), std::string::npos)
        << command << ":\n"
        << r.out;
  }
  const auto r = Invoke(kPrograms[1], "model rollback --help");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("VERSION"), std::string::npos) << r.out;
}

TEST(CommandLine, AUsageErrorNamesTheProgramAndTheOption) {
  for (const Program& p : kPrograms) {
    const auto r = Invoke(p, "--no-such-option");
    EXPECT_EQ(r.exit_code, p.usage_exit) << p.name << ": " << r.err;
    EXPECT_EQ(r.err.rfind(std::string(p.name) + ": ", 0), 0u) << p.name << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << p.name << ": " << r.out;
  }
  // Unexpected arguments are named in the order they were typed (CLI11
  // itself lists them last-first).
  const auto extras = Invoke(kPrograms[0], "--frobnicate 1 --zap");
  EXPECT_EQ(extras.exit_code, 2);
  EXPECT_EQ(extras.err.rfind("framescoped: The following arguments were not expected: "
                             "--frobnicate 1 --zap\n",
                             0),
            0u)
      << extras.err;
  const auto bad_value = Invoke(kPrograms[3], "--manifest m --out o --steps 0");
  EXPECT_EQ(bad_value.exit_code, 2);
  EXPECT_NE(bad_value.err.find("--steps: Value 0 not in range 1 to 1000000"), std::string::npos)
      << bad_value.err;
  const auto bad_version = Invoke(kPrograms[1], "model rollback five");
  EXPECT_EQ(bad_version.exit_code, 2);
  EXPECT_NE(bad_version.err.find("'five' must be an integer >= 1"), std::string::npos)
      << bad_version.err;
  const auto missing = Invoke(kPrograms[4], "--key k.pem");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("framescope-oracle: --cert is required"), std::string::npos)
      << missing.err;
}

}  // namespace
