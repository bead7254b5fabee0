// Feature files: one feature vector per line, comma-separated decimal floats,
// in frame order. Blank lines and lines starting with '#' are skipped. Every
// error names the file, the line and the column: a non-number, a NaN or
// infinity, a row whose width differs from the first row's.
//
// The reader streams: memory is one line and one row, whatever the file's length.
#pragma once

#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "framescope/base/status.h"

namespace framescope::valuation {

class FeatureCsvReader {
 public:
  // `expected_dim` 0: the first row sets the width.
  static Result<FeatureCsvReader> Open(const std::string& path, std::size_t expected_dim = 0);

  // Reads the next row into `row` (resized to the width). kEndOfStream at the end.
  Status Next(std::vector<double>& row);

  std::size_t dim() const { return dim_; }
  std::size_t line() const { return line_; }
  // Fraction of the file read so far, for progress reports.
  double progress() const;

 private:
  FeatureCsvReader() = default;
  std::string path_;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file_{nullptr, &std::fclose};
  std::string buffer_;
  std::size_t dim_ = 0;
  std::size_t line_ = 0;
  long size_bytes_ = 0;
};

// Reads a whole (small) feature file, such as a reference profile, into
// row-major values. dim is set to the width.
Status ReadFeatureRows(const std::string& path, std::vector<double>& rows, std::size_t& dim);

// The text of a feature file: "# " + `comment` on the first line, then
// `rows` (row-major, `dim` values each) one per line, %.9g (a float
// round-trips). What framescopectl profile build and framescope-eval
// profile build write (an FL-MMD profile, docs/valuation-notes.md).
// REQUIRES: dim > 0, rows.size() a multiple of dim.
std::string FeatureCsvText(std::span<const double> rows, std::size_t dim, std::string_view comment);

// The comment line of a profile file.
inline constexpr std::string_view kProfileComment =
    "framescope FL-MMD profile: one unit backbone feature per line";

}  // namespace framescope::valuation
