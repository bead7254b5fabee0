// framescope-eval merge --out DIR RUN_DIR...: joins the results of runs
// of one scenario (each `run --only ...` a batch job) into DIR: one
// results.csv, the arms' files, the validation set (which must be the
// same in every run: the same scenario and cache), and the report.
// An arm found in two runs must have the same rows in both.
#include <cstdio>
#include <filesystem>
#include <map>

#include "commands.h"
#include "evaluation_files.h"
#include "report.h"
#include "results.h"
#include "text_file.h"

namespace framescope::tools {
namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "framescope-eval: %s\n", s.message().c_str());
  return s.code() == Code::kInvalidArgument ? 2 : 1;
}

}  // namespace

int MergeCommand(int argc, char** argv) {
  std::string out;
  std::vector<std::string> runs;
  bool report = true;
  for (int i = 0; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else if (a == "--no-report") {
      report = false;
    } else if (a.rfind("--", 0) == 0) {
      return Fail(InvalidArgument("merge: unknown flag '" + a +
                                  "'\nmerge: usage: merge --out DIR [--no-report] RUN_DIR..."));
    } else {
      runs.push_back(a);
    }
  }
  if (out.empty() || runs.empty())
    return Fail(InvalidArgument("merge: usage: merge --out DIR [--no-report] RUN_DIR..."));
  std::error_code ec;
  std::filesystem::create_directories(out + "/arms", ec);
  if (ec) return Fail(IoError("cannot create '" + out + "/arms': " + ec.message()));

  std::vector<std::string> classes;
  std::vector<ResultRow> merged;
  std::map<std::string, std::string> arm_lines;  // "method,rate,seed,phase" -> its CSV line
  std::string truth;
  for (const auto& run : runs) {
    auto v = ReadValidation(run + "/validation.json");
    if (!v.ok()) return Fail(v.status());
    // Compare what the rows were measured on: the frames and their truth.
    const std::string t = ReadText(run + "/validation.json");
    const std::size_t at = t.find("\"frames\"");
    const std::string frames = at == std::string::npos ? t : t.substr(at);
    if (truth.empty()) {
      truth = frames;
      std::filesystem::copy_file(run + "/validation.json", out + "/validation.json",
                                 std::filesystem::copy_options::overwrite_existing, ec);
      if (ec) return Fail(IoError("cannot copy validation.json: " + ec.message()));
    } else if (frames != truth) {
      return Fail(InvalidArgument("merge: " + run +
                                  "/validation.json differs from the first run's: not the same "
                                  "scenario, frames or ground truth"));
    }
    std::vector<std::string> these;
    auto rows = ReadResults(run + "/results.csv", these);
    if (!rows.ok()) return Fail(rows.status());
    if (classes.empty()) classes = these;
    if (these != classes)
      return Fail(InvalidArgument("merge: " + run + "/results.csv has other class columns"));
    for (auto& r : *rows) {
      char key[512];
      std::snprintf(key, sizeof key, "%s,%g,%lld,%d", r.method.c_str(), r.rate,
                    static_cast<long long>(r.seed), r.phase);
      ResultRow timeless = r;
      timeless.train_s = 0;  // wall time differs between machines
      const std::string line = CsvLine(timeless, classes);
      auto [it, fresh] = arm_lines.emplace(key, line);
      if (!fresh) {
        if (it->second != line)
          return Fail(InvalidArgument("merge: " + run + ": arm " + key +
                                      " was run before with other results"));
        continue;
      }
      merged.push_back(std::move(r));
    }
    for (const auto& entry : std::filesystem::directory_iterator(run + "/arms", ec)) {
      if (!entry.is_directory()) continue;
      std::filesystem::copy(entry.path(), out + "/arms/" + entry.path().filename().string(),
                            std::filesystem::copy_options::recursive |
                                std::filesystem::copy_options::overwrite_existing,
                            ec);
      if (ec) return Fail(IoError("cannot copy " + entry.path().string() + ": " + ec.message()));
    }
  }
  if (Status s = WriteResults(out + "/results.csv", merged, classes); !s.ok()) return Fail(s);
  std::printf("merge: %zu rows from %zu runs in %s/results.csv\n", merged.size(), runs.size(),
              out.c_str());
  if (!report) return 0;
  if (Status s = WriteReport(out); !s.ok()) return Fail(s);
  std::printf("merge: report in %s/report.md\n", out.c_str());
  return 0;
}

int ReportCommand(int argc, char** argv) {
  if (argc != 1 || std::string(argv[0]).rfind("--", 0) == 0)
    return Fail(InvalidArgument("report: usage: report DIR (a run's or a merge's output)"));
  if (Status s = WriteReport(argv[0]); !s.ok()) return Fail(s);
  std::printf("report: %s/report.md\n", argv[0]);
  return 0;
}

}  // namespace framescope::tools
