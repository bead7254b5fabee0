#include "framescope/valuation/feature_csv.h"

#include <gtest/gtest.h>

#include <fstream>

namespace framescope::valuation {
namespace {

std::string Write(const std::string& name, const std::string& text) {
  std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

Status ReadAll(const std::string& path, std::vector<std::vector<double>>& rows) {
  auto r = FeatureCsvReader::Open(path);
  if (!r.ok()) return r.status();
  std::vector<double> row;
  while (true) {
    Status s = r->Next(row);
    if (s.code() == Code::kEndOfStream) return Status::Ok();
    if (!s.ok()) return s;
    rows.push_back(row);
  }
}

TEST(FeatureCsv, ReadsRowsSkippingBlankAndCommentLines) {
  auto path = Write("ok.csv", "# features\n1, 2.5,-3e-2\r\n\n+4,5,6\n");
  std::vector<std::vector<double>> rows;
  ASSERT_TRUE(ReadAll(path, rows).ok());
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0], (std::vector<double>{1, 2.5, -0.03}));
  EXPECT_EQ(rows[1], (std::vector<double>{4, 5, 6}));
}

// What the profile writers write, the reader reads back: every float
// exactly (%.9g round-trips a float).
TEST(FeatureCsv, WrittenTextReadsBackAsWritten) {
  const std::vector<double> rows = {static_cast<double>(0.1f),        -1.0 / 3, 1e-30, 7,
                                    static_cast<double>(3.14159274f), -0.0};
  const std::string text = FeatureCsvText(rows, 3, kProfileComment);
  EXPECT_EQ(text.rfind("# framescope FL-MMD profile", 0), 0u) << text;
  std::vector<double> back;
  std::size_t dim = 0;
  ASSERT_TRUE(ReadFeatureRows(Write("written.csv", text), back, dim).ok());
  ASSERT_EQ(dim, 3u);
  ASSERT_EQ(back.size(), rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i)
    EXPECT_EQ(static_cast<float>(back[i]), static_cast<float>(rows[i])) << i;
}

TEST(FeatureCsv, ErrorsNameFileLineAndColumn) {
  std::vector<std::vector<double>> rows;
  auto bad = Write("bad.csv", "1,2,3\n4,x5,6\n");
  EXPECT_EQ(ReadAll(bad, rows).message(), bad + ":2: column 2: 'x5' is not a number");
  auto nan = Write("nan.csv", "1,2,3\n4,5,nan\n");
  EXPECT_EQ(ReadAll(nan, rows).message(),
            nan + ":2: column 3: nan is not allowed (features must be finite)");
  auto width = Write("width.csv", "1,2,3\n\n4,5\n");
  EXPECT_EQ(ReadAll(width, rows).message(), width + ":3: 2 values, expected 3");
  auto empty_field = Write("empty.csv", "1,,3\n");
  EXPECT_EQ(ReadAll(empty_field, rows).message(), empty_field + ":1: column 2: '' is not a number");
}

TEST(FeatureCsv, MissingFileIsAClearError) {
  auto r = FeatureCsvReader::Open("/nonexistent/f.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(),
            "cannot open feature file '/nonexistent/f.csv': No such file or directory");
}

TEST(FeatureCsv, ExpectedWidthIsEnforced) {
  auto path = Write("ref.csv", "1,2\n3,4\n");
  std::vector<double> rows;
  std::size_t dim = 3;
  Status s = ReadFeatureRows(path, rows, dim);
  EXPECT_EQ(s.message(), path + ":1: 2 values, expected 3");
}

}  // namespace
}  // namespace framescope::valuation
