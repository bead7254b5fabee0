// framescope-eval from the outside: the binary, its CSV and its exit codes.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Ran {
  int exit_code;
  std::string out, err;
};

Ran Eval(const std::string& args) {
  std::string err_path = ::testing::TempDir() + "/eval.err";
  std::string cmd = std::string(FRAMESCOPE_EVAL) + " " + args + " 2>" + err_path;
  Ran r{};
  std::FILE* p = ::popen(cmd.c_str(), "r");
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream e(err_path);
  std::stringstream s;
  s << e.rdbuf();
  r.err = s.str();
  return r;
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

TEST(EvalScore, HandComputedIdenticalFrames) {
  // Five identical frames, d = 3, w = 5: one window with K = all ones, so
  // T = (w-1)/eps + 1/(w+eps) for every frame; kappa = 1, no FL-MMD yet.
  auto features = Write("same.csv", "1,2,3\n1,2,3\n1,2,3\n1,2,3\n1,2,3\n");
  auto cfg = Write("k1.toml", "[valuation]\nkappa = 1.0\n[selection]\nrate = 0.2\nblock_frames = 5\n");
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
  Ran r = Eval("score --features " + features + " --reference " + reference);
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

TEST(EvalScore, BadInputGetsAClearErrorAndNonZeroExit) {
  auto wide = Write("wide.csv", "1,2,3\n1,2\n");
  Ran r = Eval("score --features " + wide);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "framescope-eval: " + wide + ":2: 2 values, expected 3\n");

  auto nan = Write("nan.csv", "1,2,3\n1,NaN,3\n");
  r = Eval("score --features " + nan);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "framescope-eval: " + nan + ":2: column 2: NaN is not allowed (features must be finite)\n");

  auto cfg = Write("bad.toml", "[valuation]\nwindow = 1\n");
  r = Eval("score --features " + wide + " --config " + cfg);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "framescope-eval: " + cfg + ":2: valuation.window = 1: must be an odd integer >= 3 (at most 63)\n");

  r = Eval("score --video /nonexistent.avi " + kModels);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "framescope-eval: camera.source: cannot open '/nonexistent.avi': No such file or directory\n");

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
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown flag '--bogus'"), std::string::npos);
  for (const auto& out : {r.out}) EXPECT_TRUE(out.empty());
}

TEST(EvalScore, ScoresTheFirstFramesOfVtest) {
  // The real path: file camera, backbone, valuation, selection.
  auto cfg = Write("short.toml", "[selection]\nblock_frames = 50\n");
  Ran r = Eval("score --video /usr/share/doc/opencv-doc/examples/data/vtest.avi --config " + cfg + " " + kModels);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto rows = Rows(r.out);
  ASSERT_EQ(rows.size(), 796u);
  int selected = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i][0], std::to_string(i - 1));
    double tntk = std::stod(rows[i][1]);
    EXPECT_GT(tntk, 5 / 1.001 - 1e-9);        // at least w orthogonal frames' cost
    EXPECT_LT(tntk, 4 / 1e-3 + 1 + 1e-9);     // at most w identical frames' cost
    selected += rows[i][7] == "1";
  }
  EXPECT_EQ(selected, 80);  // 15 blocks of 50 frames * 5 + ceil(0.1 * 45)
}

}  // namespace
