// framescoped --check-config's deployment check (daemon/deployment_check.h):
// the packaged models load, and what cannot start is named with its key and
// path: a missing model or token file, a directory that is not there. And the
// daemon's binary exits 1 on it, creating nothing (issue 19).
#include "deployment_check.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "../support/temp_dir.h"

namespace framescope::daemon {
namespace {

namespace fs = std::filesystem;
using framescope::testing::TempDir;

config::Config Startable(const TempDir& dir) {
  config::Config c;
  c.store.dir = dir.path() + "/store";
  c.control.socket = dir.path() + "/control.sock";
  return c;
}

std::string Joined(const std::vector<std::string>& problems) {
  std::string all;
  for (const auto& p : problems) all += p + "\n";
  return all;
}

TEST(CheckDeployment, TheDefaultsWithThePackagedModelsAreStartable) {
  TempDir dir;
  const auto problems = CheckDeployment(Startable(dir), FRAMESCOPE_MODELS_DIR);
  EXPECT_TRUE(problems.empty()) << Joined(problems);
  EXPECT_FALSE(fs::exists(dir.path() + "/store")) << "the check creates nothing";
}

TEST(CheckDeployment, WhatCannotStartIsNamedWithItsKeyAndPath) {
  TempDir dir;
  config::Config c = Startable(dir);
  c.valuation.backbone.model = "missing-backbone.onnx";
  c.oracle.url = "https://127.0.0.1:8443";
  c.oracle.token_file = dir.path() + "/no-token";
  c.oracle.ca_file = dir.path() + "/no-ca.pem";
  c.control.socket = dir.path() + "/nonexistent/x.sock";
  c.metrics.textfile = dir.path() + "/no-such-dir/framescope.prom";
  std::ofstream(dir.path() + "/a-file") << "x";
  c.store.dir = dir.path() + "/a-file/store";
  const std::string all = Joined(CheckDeployment(c, FRAMESCOPE_MODELS_DIR));
  for (const std::string& want :
       {std::string("missing-backbone.onnx"), dir.path() + "/no-token",
        "oracle.ca_file = \"" + dir.path() + "/no-ca.pem\"",
        "control.socket = \"" + dir.path() + "/nonexistent/x.sock\"",
        "metrics.textfile = \"" + dir.path() + "/no-such-dir/framescope.prom\"",
        "store.dir = \"" + dir.path() + "/a-file/store\": cannot be created: '" + dir.path() +
            "/a-file' is not a directory"})
    EXPECT_NE(all.find(want), std::string::npos) << "no problem names " << want << ":\n" << all;
  EXPECT_FALSE(fs::exists(dir.path() + "/nonexistent")) << "the check creates nothing";
}

// The binary: exit 1 with the problem on stderr, nothing printed on stdout;
// and a start with a socket in a directory that is not there fails the
// same way, without creating it.
TEST(CheckDeployment, TheDaemonRefusesAndCreatesNoDirectory) {
  TempDir dir;
  const std::string cfg = dir.path() + "/framescope.toml";
  std::ofstream(cfg) << "[store]\ndir = \"" << dir.path() << "/store\"\n[control]\nsocket = \""
                     << dir.path() << "/nonexistent/x.sock\"\n";
  const std::string out = dir.path() + "/out", err = dir.path() + "/err";
  const std::string env = std::string("FRAMESCOPE_MODELS_DIR=") + FRAMESCOPE_MODELS_DIR + " ";
  int rc = std::system(
      (env + FRAMESCOPED + " --check-config --config " + cfg + " >" + out + " 2>" + err).c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  std::ifstream e(err);
  const std::string stderr_text{std::istreambuf_iterator<char>(e), {}};
  EXPECT_NE(stderr_text.find("control.socket = \"" + dir.path() + "/nonexistent/x.sock\""),
            std::string::npos)
      << stderr_text;
  EXPECT_EQ(fs::file_size(out), 0u);
  rc = std::system((env + FRAMESCOPED + " --config " + cfg + " >" + out + " 2>" + err).c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  EXPECT_FALSE(fs::exists(dir.path() + "/nonexistent")) << "the daemon created the directory";
}

}  // namespace
}  // namespace framescope::daemon
