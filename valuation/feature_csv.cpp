#include "framescope/valuation/feature_csv.h"

#include <cerrno>
#include <charconv>
#include <cmath>

namespace framescope::valuation {

Result<FeatureCsvReader> FeatureCsvReader::Open(const std::string& path, std::size_t expected_dim) {
  FeatureCsvReader r;
  r.path_ = path;
  r.dim_ = expected_dim;
  r.file_.reset(std::fopen(path.c_str(), "rb"));
  if (!r.file_) return ErrnoStatus("cannot open feature file '" + path + "'", errno);
  if (std::fseek(r.file_.get(), 0, SEEK_END) == 0) {
    r.size_bytes_ = std::ftell(r.file_.get());
    std::fseek(r.file_.get(), 0, SEEK_SET);
  }
  return r;
}

double FeatureCsvReader::progress() const {
  if (size_bytes_ <= 0) return 0;
  return static_cast<double>(std::ftell(file_.get())) / static_cast<double>(size_bytes_);
}

Status FeatureCsvReader::Next(std::vector<double>& row) {
  while (true) {
    buffer_.clear();
    int ch;
    bool any = false;
    while ((ch = std::fgetc(file_.get())) != EOF) {
      any = true;
      if (ch == '\n') break;
      buffer_.push_back(static_cast<char>(ch));
    }
    if (!any) {
      if (std::ferror(file_.get())) return IoError(path_ + ": read error");
      return EndOfStream(path_ + ": end");
    }
    ++line_;
    if (!buffer_.empty() && buffer_.back() == '\r') buffer_.pop_back();
    std::size_t start = buffer_.find_first_not_of(" \t");
    if (start == std::string::npos || buffer_[start] == '#') continue;

    const std::string where = path_ + ":" + std::to_string(line_);
    row.clear();
    const char* p = buffer_.data();
    const char* end = p + buffer_.size();
    std::size_t column = 0;
    while (true) {
      ++column;
      while (p < end && (*p == ' ' || *p == '\t')) ++p;
      const char* field_end = p;
      while (field_end < end && *field_end != ',') ++field_end;
      const char* trimmed = field_end;
      while (trimmed > p && (trimmed[-1] == ' ' || trimmed[-1] == '\t')) --trimmed;
      double v = 0;
      if (p < trimmed && *p == '+') ++p;  // from_chars rejects a leading '+'
      auto [ptr, ec] = std::from_chars(p, trimmed, v);
      if (p == trimmed || ec != std::errc() || ptr != trimmed)
        return InvalidArgument(where + ": column " + std::to_string(column) + ": '" +
                               std::string(p, trimmed) + "' is not a number");
      if (!std::isfinite(v))
        return InvalidArgument(where + ": column " + std::to_string(column) + ": " +
                               std::string(p, trimmed) +
                               " is not allowed (features must be finite)");
      row.push_back(v);
      if (field_end == end) break;
      p = field_end + 1;
    }
    if (dim_ == 0) dim_ = row.size();
    if (row.size() != dim_)
      return InvalidArgument(where + ": " + std::to_string(row.size()) + " values, expected " +
                             std::to_string(dim_));
    return Status::Ok();
  }
}

Status ReadFeatureRows(const std::string& path, std::vector<double>& rows, std::size_t& dim) {
  FS_ASSIGN_OR_RETURN(auto reader, FeatureCsvReader::Open(path, dim));
  std::vector<double> row;
  rows.clear();
  while (true) {
    Status s = reader.Next(row);
    if (s.code() == Code::kEndOfStream) break;
    FS_RETURN_IF_ERROR(s);
    rows.insert(rows.end(), row.begin(), row.end());
  }
  dim = reader.dim();
  if (rows.empty()) return InvalidArgument(path + ": no feature rows");
  return Status::Ok();
}

std::string FeatureCsvText(std::span<const double> rows, std::size_t dim,
                           std::string_view comment) {
  std::string text = "# " + std::string(comment) + "\n";
  char num[32];
  for (std::size_t i = 0; i < rows.size(); ++i) {
    std::snprintf(num, sizeof num, i % dim ? ",%.9g" : "%.9g", rows[i]);
    text += num;
    if (i % dim == dim - 1) text += '\n';
  }
  return text;
}

}  // namespace framescope::valuation
