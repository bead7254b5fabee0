#include "framescope/evaluation/results.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "framescope/base/durable_file.h"

namespace framescope::evaluation {
namespace {

// The fixed columns, in order; the class columns ap50_NAME follow "phase_name" ... see Header.
constexpr const char* kBefore[] = {
    "scenario",        "method",          "rate",         "seed",         "phase", "phase_name",
    "frames_streamed", "frames_selected", "train_frames", "replay_frames"};
constexpr const char* kAfter[] = {"map50",
                                  "map50_phase",
                                  "map50_seen",
                                  "bytes_up",
                                  "bytes_down",
                                  "filter_cloud_bytes_up",
                                  "filter_cloud_bytes_down",
                                  "train_cloud_bytes_up",
                                  "train_cloud_bytes_down",
                                  "train_s",
                                  "stream_digest",
                                  "selected_digest",
                                  "pick_run_max",
                                  "pick_near_share",
                                  "heldout_pick_distance",
                                  "mmd_cv",
                                  "kappa_min",
                                  "kappa_max",
                                  "tntk_median",
                                  "pick_boxes_mean",
                                  "pick_empty_share"};
// A results.csv written before 2026-12-24 ends at tntk_median: read, with
// the columns after it NaN, so older runs still merge with newer ones.
constexpr std::size_t kAddedAfter = 2;

std::string Num(double x) {
  if (std::isnan(x)) return "";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

// Names and methods may hold commas ("framescope:value/kappa=1" does not,
// a phase name may): quoted as CSV does.
std::string Field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        out.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        out.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.emplace_back();
    } else {
      out.back() += c;
    }
  }
  return out;
}

}  // namespace

std::string ClassName(int id) {
  static const char* kNames[] = {"person",   "bicycle", "car",   "motorcycle",
                                 "airplane", "bus",     "train", "truck"};
  if (id >= 0 && id < static_cast<int>(std::size(kNames))) return kNames[id];
  return "class" + std::to_string(id);
}

std::string CsvHeader(const std::vector<std::string>& classes) {
  std::string h;
  for (const char* c : kBefore) h += (h.empty() ? "" : ",") + std::string(c);
  for (const auto& c : classes) h += ",ap50_" + c;
  for (const char* c : kAfter) h += "," + std::string(c);
  return h;
}

std::string CsvLine(const ResultRow& r, const std::vector<std::string>& classes) {
  std::ostringstream o;
  o << Field(r.scenario) << ',' << Field(r.method) << ',' << Num(r.rate) << ',' << r.seed << ','
    << r.phase << ',' << Field(r.phase_name) << ',' << r.frames_streamed << ',' << r.frames_selected
    << ',' << r.train_frames << ',' << r.replay_frames;
  for (const auto& c : classes) {
    auto it = r.ap50.find(c);
    o << ',' << (it == r.ap50.end() ? "" : Num(it->second));
  }
  o << ',' << Num(r.map50) << ',' << Num(r.map50_phase) << ',' << Num(r.map50_seen) << ','
    << r.bytes_up << ',' << r.bytes_down << ',' << r.filter_cloud_bytes_up << ','
    << r.filter_cloud_bytes_down << ',' << r.train_cloud_bytes_up << ',' << r.train_cloud_bytes_down
    << ',' << Num(r.train_s) << ',' << r.stream_digest << ',' << r.selected_digest << ','
    << r.pick_run_max << ',' << Num(r.pick_near_share) << ',' << Num(r.heldout_pick_distance) << ','
    << Num(r.mmd_cv) << ',' << Num(r.kappa_min) << ',' << Num(r.kappa_max) << ','
    << Num(r.tntk_median) << ',' << Num(r.pick_boxes_mean) << ',' << Num(r.pick_empty_share);
  return o.str();
}

Status WriteResults(const std::string& path, const std::vector<ResultRow>& rows,
                    const std::vector<std::string>& classes) {
  std::string text = CsvHeader(classes) + "\n";
  for (const auto& r : rows) text += CsvLine(r, classes) + "\n";
  return WriteFileDurably(path, text);
}

Result<std::vector<ResultRow>> ReadResults(const std::string& path,
                                           std::vector<std::string>& classes) {
  std::ifstream in(path);
  if (!in) return ErrnoStatus("cannot read '" + path + "'", errno);
  std::string line;
  // A CSV saved with CRLF line ends (RFC 4180's, a spreadsheet's) reads as
  // one with LF: the '\r' is not part of the last field.
  const auto read_line = [&] {
    if (!std::getline(in, line)) return false;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    return true;
  };
  if (!read_line()) return InvalidArgument(path + ":1: empty, expected the header");
  const auto header = SplitCsv(line);
  const std::size_t nb = std::size(kBefore);
  // The header's last column says which layout it is.
  const bool older =
      !header.empty() && header.back() == kAfter[std::size(kAfter) - kAddedAfter - 1];
  const std::size_t na = std::size(kAfter) - (older ? kAddedAfter : 0);
  if (header.size() < nb + na)
    return InvalidArgument(path + ":1: not a framescope-eval results.csv header");
  classes.clear();
  for (std::size_t i = 0; i < header.size(); ++i) {
    const bool before = i < nb, after = i >= header.size() - na;
    const std::string want = before ? kBefore[i] : after ? kAfter[i - (header.size() - na)] : "";
    if (!before && !after) {
      if (header[i].rfind("ap50_", 0) != 0)
        return InvalidArgument(path + ":1: column " + std::to_string(i + 1) + " '" + header[i] +
                               "': expected ap50_CLASS");
      classes.push_back(header[i].substr(5));
    } else if (header[i] != want) {
      return InvalidArgument(path + ":1: column " + std::to_string(i + 1) + " is '" + header[i] +
                             "', expected '" + want + "'");
    }
  }
  std::vector<ResultRow> rows;
  for (int n = 2; read_line(); ++n) {
    if (line.empty()) continue;
    const auto f = SplitCsv(line);
    if (f.size() != header.size())
      return InvalidArgument(path + ":" + std::to_string(n) + ": " + std::to_string(f.size()) +
                             " fields, the header has " + std::to_string(header.size()));
    std::size_t col = 0;
    Status bad;
    auto num = [&](const std::string& s) {
      if (s.empty()) return std::nan("");
      char* end = nullptr;
      const double x = std::strtod(s.c_str(), &end);
      if (*end != '\0' && bad.ok())
        bad = InvalidArgument(path + ":" + std::to_string(n) + ": column '" + header[col - 1] +
                              "' = '" + s + "': not a number");
      return x;
    };
    auto next = [&]() -> const std::string& { return f[col++]; };
    auto integer = [&]() {
      const double x = num(next());
      return std::isnan(x) ? std::int64_t{0} : static_cast<std::int64_t>(std::llround(x));
    };
    ResultRow r;
    r.scenario = next();
    r.method = next();
    r.rate = num(next());
    r.seed = integer();
    r.phase = static_cast<int>(integer());
    r.phase_name = next();
    r.frames_streamed = integer();
    r.frames_selected = integer();
    r.train_frames = integer();
    r.replay_frames = integer();
    for (const auto& c : classes) r.ap50[c] = num(next());
    r.map50 = num(next());
    r.map50_phase = num(next());
    r.map50_seen = num(next());
    r.bytes_up = integer();
    r.bytes_down = integer();
    r.filter_cloud_bytes_up = integer();
    r.filter_cloud_bytes_down = integer();
    r.train_cloud_bytes_up = integer();
    r.train_cloud_bytes_down = integer();
    r.train_s = num(next());
    r.stream_digest = next();
    r.selected_digest = next();
    r.pick_run_max = integer();
    r.pick_near_share = num(next());
    r.heldout_pick_distance = num(next());
    r.mmd_cv = num(next());
    r.kappa_min = num(next());
    r.kappa_max = num(next());
    r.tntk_median = num(next());
    r.pick_boxes_mean = older ? std::nan("") : num(next());
    r.pick_empty_share = older ? std::nan("") : num(next());
    if (!bad.ok()) return bad;
    rows.push_back(std::move(r));
  }
  return rows;
}

}  // namespace framescope::evaluation
