// framescope-eval merge --out DIR RUN_DIR...: joins the results of runs
// of one scenario (each `run --only ...` a batch job) into DIR: one
// results.csv, the arms' files, the validation set (which must be the
// same in every run: the same scenario and cache), and the report.
// An arm found in two runs must have the same rows in both.
// framescope-eval report DIR writes a run's report again, and
// framescope-eval pool --out DIR RUN_DIR... reads runs of different noise
// draws as one experiment (pooled_draws.h).
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "framescope/evaluation/evaluation_files.h"
#include "framescope/evaluation/pooled_draws.h"
#include "framescope/evaluation/report.h"
#include "framescope/evaluation/results.h"
#include "framescope/evaluation/text_file.h"

namespace framescope::evaluation {
namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "framescope-eval: %s\n", s.message().c_str());
  return s.code() == Code::kInvalidArgument ? 2 : 1;
}

struct MergeArgs {
  std::string out;
  std::vector<std::string> runs;
  bool no_report = false;
};

int Merge(MergeArgs& a) {
  const std::string& out = a.out;
  const std::vector<std::string>& runs = a.runs;
  const bool report = !a.no_report;
  std::error_code ec;
  std::filesystem::create_directories(out + "/arms", ec);
  if (ec) return Fail(IoError("cannot create '" + out + "/arms': " + ec.message()));

  std::vector<std::string> classes;
  std::vector<ResultRow> merged;
  std::map<std::string, std::string> arm_lines;  // "method,rate,seed,phase" -> its CSV line
  std::string truth;
  std::uint64_t first_draw = 0;
  std::string first_labels;
  for (const auto& run : runs) {
    auto v = ReadValidation(run + "/validation.json");
    if (!v.ok()) return Fail(v.status());
    // The held-out truth is the same under every draw of the noise; the
    // streamed frames are not, so runs of different draws never merge.
    if (&run == &runs.front()) first_draw = v->pixel_seed;
    if (v->pixel_seed != first_draw)
      return Fail(InvalidArgument("merge: " + run +
                                  "/validation.json differs from the first run's: "
                                  "noise and rain draw " +
                                  std::to_string(v->pixel_seed) +
                                  " (--pixel-seed), the first run's " +
                                  std::to_string(first_draw)));
    // Heads trained on other labels are another experiment.
    if (&run == &runs.front()) first_labels = v->train_labels;
    if (v->train_labels != first_labels)
      return Fail(InvalidArgument("merge: " + run +
                                  "/validation.json differs from the first run's: training "
                                  "labels of the frame " +
                                  v->train_labels + " (--labels), the first run's " +
                                  first_labels));
    // Compare what the rows were measured on: the frames and their truth.
    // train_labels, compared above, is left out: a file from before it
    // existed lacks it and means "sent".
    auto parsed = nlohmann::json::parse(ReadText(run + "/validation.json"), nullptr, false);
    if (parsed.is_object()) parsed.erase("train_labels");
    const std::string t = parsed.is_discarded() ? std::string() : parsed.dump();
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

}  // namespace

void AddMergeCommand(CLI::App& app, CommandRun& run) {
  auto a = std::make_shared<MergeArgs>();
  auto* cmd = app.add_subcommand(
      "merge", "joins runs of one scenario (say, one --only arm each) into DIR and reports");
  cmd->add_option("--out", a->out, "the merged run's directory")->required();
  cmd->add_flag("--no-report", a->no_report, "merge the results only");
  cmd->add_option("RUN_DIR", a->runs, "the runs to join")->required();
  cmd->callback([a, &run] { run = [a] { return Merge(*a); }; });
}

void AddReportCommand(CLI::App& app, CommandRun& run) {
  auto dir = std::make_shared<std::string>();
  auto* cmd =
      app.add_subcommand("report", "writes DIR/report.md and DIR/plots/ again from DIR's results");
  cmd->add_option("DIR", *dir, "a run's or a merge's output")->required();
  cmd->callback([dir, &run] {
    run = [dir] {
      if (Status s = WriteReport(*dir); !s.ok()) return Fail(s);
      std::printf("report: %s/report.md\n", dir->c_str());
      return 0;
    };
  });
}

void AddPoolCommand(CLI::App& app, CommandRun& run) {
  auto out = std::make_shared<std::string>();
  auto runs = std::make_shared<std::vector<std::string>>();
  auto* cmd = app.add_subcommand(
      "pool",
      "reads runs of one scenario under different draws of its noise (run --pixel-seed) "
      "as one experiment: DIR/pooled.md");
  cmd->add_option("--out", *out, "where pooled.md goes")->required();
  cmd->add_option("RUN_DIR", *runs, "a run or merge of each draw")->required();
  cmd->callback([out, runs, &run] {
    run = [out, runs] {
      if (Status s = WritePooledDraws(*runs, *out); !s.ok()) return Fail(s);
      std::printf("pool: %zu draws in %s/pooled.md\n", runs->size(), out->c_str());
      return 0;
    };
  });
}

}  // namespace framescope::evaluation
