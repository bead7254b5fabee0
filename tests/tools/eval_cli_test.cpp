// framescope-eval from the outside: the binary, its CSV and its exit codes.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../support/process.h"
#include "../valuation/reference_formulas.h"

namespace {

using framescope::testing::Ran;

Ran Eval(const std::string& args) {
  return framescope::testing::RunShell(std::string(FRAMESCOPE_EVAL) + " " + args,
                                       ::testing::TempDir());
}

std::string Write(const std::string& name, const std::string& text) {
  std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

std::vector<std::vector<std::string>> Rows(const std::string& csv) {
  std::vector<std::vector<std::string>> rows;
  std::stringstream in(csv);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream l(line);
    std::string cell;
    while (std::getline(l, cell, ',')) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

const std::string kModels = std::string("--models-dir ") + FRAMESCOPE_MODELS_DIR;

// The hand-computed cases check the formulas of docs/valuation-notes.md on
// the features as given; the default standardises them first (checked
// against its own slow reference in valuation_test), so they ask for "raw".
const std::string kRaw = "[valuation]\nfeatures = \"raw\"\n";

TEST(EvalScore, HandComputedIdenticalFrames) {
  // Five identical frames, d = 3, w = 5: one window with K = all ones, so
  // T = (w-1)/eps + 1/(w+eps) for every frame; kappa = 1, no FL-MMD yet.
  auto features = Write("same.csv", "1,2,3\n1,2,3\n1,2,3\n1,2,3\n1,2,3\n");
  auto cfg = Write("k1.toml", kRaw + "kappa = 1.0\n[selection]\nrate = 0.2\nblock_frames = 5\n");
  Ran r = Eval("score --features " + features + " --config " + cfg);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto rows = Rows(r.out);
  ASSERT_EQ(rows.size(), 6u);
  EXPECT_EQ(r.out.substr(0, r.out.find('\n')), "seq,tntk,dynamics,w_s,mmd,value,final_at,selected");
  const double t = 4 / 1e-3 + 1 / (5 + 1e-3);
  int selected = 0;
  for (int i = 1; i <= 5; ++i) {
    ASSERT_EQ(rows[i].size(), 8u);
    EXPECT_EQ(rows[i][0], std::to_string(i - 1));
    EXPECT_NEAR(std::stod(rows[i][1]), t, 1e-6 * t);
    EXPECT_NEAR(std::stod(rows[i][2]), 0, 1e-12);
    EXPECT_EQ(rows[i][3], "1");
    EXPECT_EQ(rows[i][4], "0");
    EXPECT_NEAR(std::stod(rows[i][5]), -t, 1e-6 * t);
    EXPECT_EQ(rows[i][6], "4");  // all final when the only window closed
    selected += rows[i][7] == "1";
  }
  EXPECT_EQ(selected, 1);  // ceil(0.2 * 5)
}

TEST(EvalScore, OrthogonalFramesAndTheirReference) {
  auto features = Write("orth.csv", "1,0,0\n0,1,0\n0,0,1\n");
  auto reference = Write("ref.csv", "1,0,0\n1,0,0\n");
  auto cfg = Write("raw.toml", kRaw);
  Ran r = Eval("score --features " + features + " --reference " + reference + " --config " + cfg);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto rows = Rows(r.out);
  ASSERT_EQ(rows.size(), 4u);
  // A segment of 3 < w frames: one partial window of mutually orthogonal
  // frames, T = 3 / (1 + eps). The reference is frame 0's direction, so
  // frame 0 has d = 0 and the others d = sqrt(2 - 2 exp(-1 / sigma^2)),
  // sigma = 1 by the fallback for identical references.
  for (int i = 1; i <= 3; ++i) EXPECT_NEAR(std::stod(rows[i][1]), 3 / 1.001, 1e-6);
  EXPECT_NEAR(std::stod(rows[1][4]), 0, 1e-9);
  const double d = std::sqrt(2 - 2 * std::exp(-1.0));
  EXPECT_NEAR(std::stod(rows[2][4]), d, 1e-6 * d);
  EXPECT_NEAR(std::stod(rows[3][4]), d, 1e-6 * d);
}

TEST(EvalScore, HandComputedJump) {
  // d = 2: A A A B B B B with A, B orthogonal; M = 1 - cos = 1 only at the
  // jump (frame 2), so w_s = 1 + 1 / theta = 11 there and 1 elsewhere.
  auto features = Write("jump.csv", "1,0\n1,0\n1,0\n0,1\n0,1\n0,1\n0,1\n");
  Ran r = Eval("score --features " + features + " --config " + Write("raw.toml", kRaw));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto rows = Rows(r.out);
  ASSERT_EQ(rows.size(), 8u);
  for (int i = 1; i <= 7; ++i) {
    EXPECT_NEAR(std::stod(rows[i][2]), i == 3 ? 1.0 : 0.0, 1e-12) << i;
    EXPECT_EQ(rows[i][3], i == 3 ? "11" : "1") << i;
  }
}

TEST(EvalScore, TheDefaultStandardisesTheFeatures) {
  // Frames that share one large component: as given, every window is
  // nearly rank one and T sits near its ceiling (w - 1) / eps; standardised
  // by the frames before, the same frames are nearly orthogonal.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  std::string csv;
  for (int i = 0; i < 80; ++i) {
    csv += "5";  // 15 small independent dimensions, more than w, so windows can be full rank
    for (int k = 0; k < 15; ++k) csv += "," + std::to_string(0.03 * g(rng));
    csv += "\n";
  }
  auto features = Write("shared.csv", csv);
  auto median_tntk = [&](const std::string& args) {
    Ran r = Eval("score --features " + features + args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::vector<double> t;
    auto rows = Rows(r.out);
    for (std::size_t i = 1; i < rows.size(); ++i) t.push_back(std::stod(rows[i][1]));
    if (t.empty()) return 0.0;
    std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
    return t[t.size() / 2];
  };
  const double raw = median_tntk(" --config " + Write("shared-raw.toml", kRaw));
  const double standardised = median_tntk("");
  EXPECT_GT(raw, 0.5 * 4 / 1e-3)
      << "raw features must be near the ceiling for the test to mean anything";
  EXPECT_LT(standardised, 0.1 * raw);
}

// Random features, written and scored through the binary, against the
// formulas of docs/valuation.md computed here the slow way: 1e-6 relative.
class EvalFormulas : public ::testing::TestWithParam<const char*> {};

TEST_P(EvalFormulas, AgreeToOneInAMillion) {
  std::mt19937_64 rng(17);
  std::normal_distribution<double> g;
  std::vector<Eigen::VectorXd> x;
  Eigen::VectorXd v(3);
  v << 1, 2, 3;
  std::string csv;
  char buf[64];
  for (int i = 0; i < 40; ++i) {
    for (int k = 0; k < 3; ++k) v(k) = (i % 9 == 0) ? g(rng) : v(k) + 0.2 * g(rng);
    // Printed with full precision; the reference uses the same rounded values.
    for (int k = 0; k < 3; ++k) {
      std::snprintf(buf, sizeof buf, "%.17g", v(k));
      csv += std::string(k ? "," : "") + buf;
      v(k) = std::strtod(buf, nullptr);
    }
    csv += "\n";
    x.push_back(v);
  }
  auto features = Write("random.csv", csv);
  auto cfg = Write(std::string("formula-") + GetParam() + ".toml",
                   kRaw + "dynamics = \"" + GetParam() + "\"\nkappa = 1.0\nmu = 1.0\n");
  Ran r = Eval("score --features " + features + " --config " + cfg);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto rows = Rows(r.out);
  ASSERT_EQ(rows.size(), 41u);
  framescope::config::ValuationConfig c;
  c.dynamics = *framescope::config::ParseChoice<framescope::config::Dynamics>(GetParam());
  auto want = framescope::valuation::testing::RefSegment(x, c);
  for (int i = 0; i < 40; ++i) {
    const auto& row = rows[static_cast<std::size_t>(i) + 1];
    EXPECT_NEAR(std::stod(row[1]), want[i].tntk, 1e-6 * want[i].tntk) << i;
    EXPECT_NEAR(std::stod(row[2]), want[i].dynamics, 1e-6 * std::max(1e-3, want[i].dynamics)) << i;
    EXPECT_NEAR(std::stod(row[3]), want[i].w_s, 1e-6 * want[i].w_s) << i;
    EXPECT_NEAR(std::stod(row[5]), -want[i].tntk, 1e-6 * want[i].tntk)
        << i;  // kappa 1, no FL-MMD yet
  }
}

INSTANTIATE_TEST_SUITE_P(BothModes, EvalFormulas, ::testing::Values("paper", "value"));

TEST(EvalScore, ThetaChangesNothingInPaperModeAndSomethingInValueMode) {
  std::string csv;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  for (int i = 0; i < 60; ++i)
    csv += std::to_string(g(rng)) + "," + std::to_string(g(rng)) + ",1\n";
  auto features = Write("theta.csv", csv);
  auto run = [&](const std::string& mode, double theta) {
    auto cfg =
        Write("theta-" + mode + std::to_string(theta) + ".toml",
              "[valuation]\ndynamics = \"" + mode + "\"\ntheta = " + std::to_string(theta) + "\n");
    Ran r = Eval("score --features " + features + " --config " + cfg);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return Rows(r.out);
  };
  auto a = run("paper", 0.05), b = run("paper", 0.5);
  ASSERT_EQ(a.size(), b.size());
  int w_s_differ = 0;
  for (std::size_t i = 1; i < a.size(); ++i) {
    EXPECT_EQ(a[i][1], b[i][1]) << "tntk, frame " << i - 1;
    EXPECT_EQ(a[i][5], b[i][5]) << "value, frame " << i - 1;
    EXPECT_EQ(a[i][7], b[i][7]) << "selected, frame " << i - 1;
    w_s_differ += a[i][3] != b[i][3];
  }
  EXPECT_GT(w_s_differ, 5) << "theta must matter to w_s for the test to mean anything";
  auto c = run("value", 0.05), d = run("value", 0.5);
  int tntk_differ = 0;
  for (std::size_t i = 1; i < c.size(); ++i) tntk_differ += c[i][1] != d[i][1];
  EXPECT_GT(tntk_differ, 5);
}

TEST(EvalScore, BadInputGetsAClearErrorAndNonZeroExit) {
  auto wide = Write("wide.csv", "1,2,3\n1,2\n");
  Ran r = Eval("score --features " + wide);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "framescope-eval: " + wide + ":2: 2 values, expected 3\n");

  auto nan = Write("nan.csv", "1,2,3\n1,NaN,3\n");
  r = Eval("score --features " + nan);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "framescope-eval: " + nan +
                       ":2: column 2: NaN is not allowed (features must be finite)\n");

  auto cfg = Write("bad.toml", "[valuation]\nwindow = 1\n");
  r = Eval("score --features " + wide + " --config " + cfg);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "framescope-eval: " + cfg +
                       ":2: valuation.window = 1: must be an odd integer >= 3 (at most 63)\n");

  r = Eval("score --video /nonexistent.avi " + kModels);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err,
            "framescope-eval: camera.source: cannot open '/nonexistent.avi': No such file or "
            "directory\n");

  auto corrupt = Write("corrupt.avi", "RIFF....AVI LIST garbage garbage garbage");
  r = Eval("score --video " + corrupt + " " + kModels);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is not a video OpenCV can decode"), std::string::npos) << r.err;

  auto not_model = Write("not-model.onnx", "definitely not a protobuf");
  auto model_cfg = Write("model.toml", "[valuation.backbone]\nmodel = \"" + not_model + "\"\n");
  r = Eval("score --video /usr/share/doc/opencv-doc/examples/data/vtest.avi --config " + model_cfg);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is not an ONNX model OpenCV can load"), std::string::npos) << r.err;

  r = Eval("score --features " + wide + " --bogus 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err.rfind("framescope-eval: The following arguments were not expected: ", 0), 0u)
      << r.err;
  EXPECT_NE(r.err.find("--bogus"), std::string::npos) << r.err;
  for (const auto& out : {r.out}) EXPECT_TRUE(out.empty());
}

TEST(EvalScore, ScoresTheFirstFramesOfVtest) {
  // The real path: file camera, backbone, valuation, selection.
  auto cfg = Write("short.toml", "[selection]\nblock_frames = 50\n");
  Ran r = Eval("score --video /usr/share/doc/opencv-doc/examples/data/vtest.avi --config " + cfg +
               " " + kModels);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto rows = Rows(r.out);
  ASSERT_EQ(rows.size(), 796u);
  int selected = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i][0], std::to_string(i - 1));
    double tntk = std::stod(rows[i][1]);
    EXPECT_GT(tntk, 5 / 1.001 - 1e-9);     // at least w orthogonal frames' cost
    EXPECT_LT(tntk, 4 / 1e-3 + 1 + 1e-9);  // at most w identical frames' cost
    selected += rows[i][7] == "1";
  }
  EXPECT_EQ(selected, 80);  // 15 blocks of 50 frames * 5 + ceil(0.1 * 45)
}

}  // namespace

namespace {

TEST(EvalProfile, BuildsAReferenceThatScoreAndTheConfigRead) {
  auto cfg = Write("profile.toml", "[valuation.mmd]\nreservoir = 40\n");
  std::string out = ::testing::TempDir() + "/vtest.profile";
  Ran r = Eval("profile build --video /usr/share/doc/opencv-doc/examples/data/vtest.avi --out " +
               out + " --config " + cfg + " " + kModels);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(out);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line[0], '#');
  int rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    std::vector<std::string> cells;
    std::stringstream l(line);
    double sq = 0;
    for (std::string c; std::getline(l, c, ',');) {
      cells.push_back(c);
      sq += std::stod(c) * std::stod(c);
    }
    ASSERT_EQ(cells.size(), 528u);
    EXPECT_NEAR(sq, 1.0, 1e-5) << "unit features";
  }
  EXPECT_EQ(rows, 40);
  // The profile is a reference for score: every frame has FL-MMD from the start.
  auto features = Write("few.csv", [&] {
    std::ifstream again(out);
    std::string all, l;
    std::getline(again, l);
    for (int i = 0; i < 6 && std::getline(again, l); ++i) all += l + "\n";
    return all;
  }());
  r = Eval("score --features " + features + " --reference " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto scored = Rows(r.out);
  ASSERT_EQ(scored.size(), 7u);
  for (std::size_t i = 1; i < scored.size(); ++i) EXPECT_GT(std::stod(scored[i][4]), 0) << i;

  r = Eval("profile build --video /nonexistent.avi --out " + out + " " + kModels);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot open '/nonexistent.avi'"), std::string::npos) << r.err;
}

TEST(EvalBootstrap, TrainsAFirstHeadOnFootageTheOracleLabels) {
  const std::string out = ::testing::TempDir() + "/bootstrap-model";
  const std::string vtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  Ran r = Eval("bootstrap --video " + vtest + " --every 8 --max-frames 80 --steps 150 --out " +
               out + " --trainer " + FRAMESCOPE_TRAIN + " " + kModels);
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("use it: [learning] head = \"" + out + "\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("done steps=150"), std::string::npos) << "the trainer ran: " << r.out;
  std::ifstream summary_file(out + "/bootstrap.json");
  const auto summary = nlohmann::json::parse(summary_file, nullptr, false);
  ASSERT_TRUE(summary.is_object());
  EXPECT_EQ(summary["frames"], 80);
  EXPECT_EQ(summary["validation_frames"], 16);  // every 5th, evenly spaced
  EXPECT_GT(summary["labels"].get<int>(), 80 * 3) << "vtest has several people per frame";
  // A working detector: held-out person AP@50 against the oracle's labels.
  EXPECT_GT(summary["validation"]["ap50"]["0"].get<double>(), 0.3) << summary.dump();
  std::ifstream manifest(out + "/data/manifest.jsonl");
  int lines = 0;
  for (std::string l; std::getline(manifest, l);) lines += !l.empty();
  EXPECT_EQ(lines, 80);

  r = Eval("bootstrap --video " + vtest);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("framescope-eval: --out is required"), std::string::npos) << r.err;
  r = Eval("bootstrap --out " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give exactly one of --video PATH or --images DIR"), std::string::npos)
      << r.err;
  r = Eval("bootstrap --video " + vtest + " --every 0 --out " + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--every: '0' must be an integer >= 1"), std::string::npos) << r.err;
  r = Eval("bootstrap --video /nonexistent.avi --out " + out + " " + kModels);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot open '/nonexistent.avi'"), std::string::npos) << r.err;
}

}  // namespace
