// framescope-eval run --scenario FILE --out DIR: every arm of a scenario
// (docs/evaluation.md). Prepares the scenario once (frames, features,
// labels: cached in --cache, by default DIR/cache), runs the arms on
// --jobs threads, and writes
//   DIR/results.csv              one row per method, rate, seed and phase
//   DIR/validation.json          the held-out frames' ground truth
//   DIR/arms/SLUG/detections.json  the last head's boxes on them (bootstrap)
//   DIR/arms/SLUG/head-pN.json   the head after each phase
//   DIR/report.md, DIR/*.png     the report (report.h)
// --only METHOD:RATE:SEED runs one arm (any number of --only): a batch job
// per arm, joined afterwards by `framescope-eval merge`.
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "commands.h"
#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/evaluation/arm.h"
#include "framescope/evaluation/evaluation_files.h"
#include "framescope/evaluation/local_oracle.h"
#include "framescope/evaluation/prepared_scenario.h"
#include "framescope/evaluation/report.h"
#include "framescope/evaluation/scenario.h"
#include "framescope/oracle/client.h"

namespace framescope::evaluation {
namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "framescope-eval: %s\n", s.message().c_str());
  return s.code() == Code::kInvalidArgument ? 2 : 1;
}

// METHOD:RATE:SEED, the method itself may hold colons (framescope:paper).
Result<ArmSpec> ParseOnly(const std::string& text, const scenario::Scenario& sc) {
  const std::size_t b = text.rfind(':');
  const std::size_t a =
      b == std::string::npos || b == 0 ? std::string::npos : text.rfind(':', b - 1);
  if (a == std::string::npos)
    return InvalidArgument("--only " + text + ": must be METHOD:RATE:SEED");
  ArmSpec arm;
  const std::string method = text.substr(0, a), rate = text.substr(a + 1, b - a - 1),
                    seed = text.substr(b + 1);
  bool found = false;
  for (const auto& m : sc.methods)
    if (m.name == method) {
      arm.method = m;
      found = true;
    }
  if (!found)
    return InvalidArgument("--only " + text + ": the scenario has no method '" + method + "'");
  char* end = nullptr;
  arm.rate = std::strtod(rate.c_str(), &end);
  bool rate_ok = !rate.empty() && *end == '\0';
  bool in_scenario = false;
  for (double r : sc.rates) in_scenario = in_scenario || std::abs(r - arm.rate) < 1e-12;
  if (!rate_ok || !in_scenario)
    return InvalidArgument("--only " + text + ": rate '" + rate + "' is not one of the scenario's");
  arm.seed = std::strtoll(seed.c_str(), &end, 10);
  bool seed_in = false;
  for (auto s : sc.seeds) seed_in = seed_in || s == arm.seed;
  if (seed.empty() || *end != '\0' || !seed_in)
    return InvalidArgument("--only " + text + ": seed '" + seed + "' is not one of the scenario's");
  return arm;
}

struct RunArgs {
  std::string scenario_path, out, cache, models_dir;
  std::vector<std::string> only;
  int jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::uint64_t pixel_seed = 0;
  TrainLabels labels = TrainLabels::kSent;
  bool no_report = false;
};

int Run(RunArgs& args) {
  auto& [scenario_path, out, cache, models_dir, only, jobs, pixel_seed, labels, no_report] = args;
  const bool report = !no_report;
  auto sc = scenario::LoadScenario(scenario_path);
  if (!sc.ok()) return Fail(sc.status());
  std::vector<ArmSpec> arms;
  if (only.empty()) {
    // At 100% every method selects every frame: one arm per seed, the first
    // method's, serves all (the report reads any method's 100% arm).
    for (const auto& m : sc->methods)
      for (double r : sc->rates)
        if (r < 1.0 || &m == &sc->methods.front())
          for (auto s : sc->seeds) arms.push_back({m, r, s});
  } else {
    for (const auto& o : only) {
      auto a = ParseOnly(o, *sc);
      if (!a.ok()) return Fail(a.status());
      arms.push_back(*a);
    }
  }
  if (models_dir.empty()) {
    const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
    models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
  }
  if (cache.empty()) cache = out + "/cache";
  std::error_code ec;
  std::filesystem::create_directories(out + "/arms", ec);
  if (ec) return Fail(IoError("cannot create '" + out + "/arms': " + ec.message()));

  // The oracle: the scenario's, or our own on loopback, started only when
  // a label is not in the cache.
  PrepareOptions prep;
  prep.cache_dir = cache;
  prep.models_dir = models_dir;
  prep.pixel_seed = pixel_seed;
  prep.labels = labels;
  prep.labeler.batch_frames = static_cast<int>(sc->config.oracle.batch_frames);
  std::unique_ptr<LocalOracle> local;
  prep.labeler.connect = [&]() -> Result<oracle::ClientOptions> {
    oracle::ClientOptions client;
    client.model = sc->config.oracle.model;
    client.timeout_ms = std::max<std::int64_t>(sc->config.oracle.timeout_ms, 120000);
    client.connect_timeout_ms = sc->config.oracle.connect_timeout_ms;
    std::string token_file = sc->oracle.token_file;
    if (sc->oracle.url.empty()) {
      FS_ASSIGN_OR_RETURN(auto o, LocalOracle::Start(out + "/oracle", models_dir, 2, 120000));
      local = std::move(o);
      client.url = local->url();
      client.ca_file = local->ca_file();
      token_file = local->token_file();
      std::fprintf(stderr, "framescope-eval: oracle: framescope-oracle on %s (log %s)\n",
                   local->url().c_str(), local->log_file().c_str());
    } else {
      client.url = sc->oracle.url;
      client.ca_file = sc->oracle.ca_file;
      client.insecure = sc->oracle.insecure;
      if (client.insecure)
        std::fprintf(stderr, "framescope-eval: oracle.insecure: TLS is NOT verified for %s\n",
                     client.url.c_str());
    }
    FS_ASSIGN_OR_RETURN(auto token, oracle::LoadToken(token_file));
    client.token = token;
    return client;
  };
  const auto t_prepare = std::chrono::steady_clock::now();
  auto prepared = Prepare(*sc, prep);
  if (!prepared.ok()) return Fail(prepared.status());
  local.reset();  // every label is in the cache now
  std::fprintf(
      stderr, "framescope-eval: prepared %zu phases in %s\n", (*prepared)->phases.size(),
      FormatDuration(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t_prepare).count())
          .c_str());
  if (Status s = WriteValidation(out + "/validation.json", *sc, **prepared); !s.ok())
    return Fail(s);

  // The arms, `jobs` at a time; results in arm order whatever finishes first.
  std::vector<Result<ArmResult>> results(arms.size(), Result<ArmResult>(Internal("not run")));
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  std::size_t finished = 0;
  const auto t_arms = std::chrono::steady_clock::now();
  auto worker = [&] {
    for (;;) {
      const std::size_t k = next.fetch_add(1);
      if (k >= arms.size()) return;
      const auto t0 = std::chrono::steady_clock::now();
      const std::string dir = out + "/arms/" + arms[k].Slug();
      results[k] = RunArm(*sc, **prepared, arms[k], dir);
      if (results[k].ok()) {
        Status s = WriteDetections(dir + "/detections.json", results[k]->final_detections);
        if (s.ok()) s = WriteResults(dir + "/rows.csv", results[k]->rows, ClassNames(*sc));
        if (!s.ok()) results[k] = s;
      }
      std::lock_guard<std::mutex> lock(mu);
      ++finished;
      const double spent =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t_arms).count();
      const double left =
          spent / static_cast<double>(finished) * static_cast<double>(arms.size() - finished);
      const double took =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::fprintf(stderr, "framescope-eval: arm %zu/%zu %s rate %g seed %lld: %s in %s, %s left\n",
                   finished, arms.size(), arms[k].method.name.c_str(), arms[k].rate,
                   static_cast<long long>(arms[k].seed),
                   results[k].ok() ? "done" : results[k].status().message().c_str(),
                   FormatDuration(took).c_str(), FormatDuration(left).c_str());
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < std::min<int>(jobs, static_cast<int>(arms.size())); ++t)
    pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  std::vector<ResultRow> rows;
  for (auto& r : results) {
    if (!r.ok()) return Fail(r.status());
    for (auto& row : r->rows) rows.push_back(std::move(row));
  }
  if (Status s = WriteResults(out + "/results.csv", rows, ClassNames(*sc)); !s.ok()) return Fail(s);
  std::printf("run: %zu arms, %zu rows in %s/results.csv\n", arms.size(), rows.size(), out.c_str());
  if (!report) return 0;
  if (Status s = WriteReport(out); !s.ok()) return Fail(s);
  std::printf("run: report in %s/report.md\n", out.c_str());
  return 0;
}

}  // namespace

void AddRunCommand(CLI::App& app, CommandRun& run) {
  auto a = std::make_shared<RunArgs>();
  auto* cmd = app.add_subcommand(
      "run",
      "an evaluation scenario (docs/evaluation.md): every method, rate and seed it names, "
      "through the daemon's valuation, selection, replay, trainer and validation; "
      "DIR/results.csv, DIR/report.md, DIR/plots/*.png");
  cmd->add_option("--scenario", a->scenario_path, "the scenario file")->required();
  cmd->add_option("--out", a->out, "the run's directory")->required();
  cmd->add_option("--cache", a->cache,
                  "frames, features and oracle labels, kept between runs (default: DIR/cache)");
  cmd->add_option("--only", a->only, "run only this arm, METHOD:RATE:SEED (repeatable)");
  cmd->add_option("--jobs", a->jobs, "arms at once (default: the CPUs)")->check(CLI::Range(1, 256));
  cmd->add_option("--models-dir", a->models_dir, "where relative model paths are found");
  cmd->add_option("--pixel-seed", a->pixel_seed,
                  "draw the phases' noise and rain again with this seed (default 0: the draw "
                  "the shipped reports use), to check a result against redrawing the scenario");
  cmd->add_option("--labels", a->labels,
                  "what the oracle labels a picked frame from: sent (default: the JPEG the "
                  "vehicle sent, under the phase's condition) or clean (the frame before its "
                  "condition, as the held-out truth is), to see what the oracle's misses cost")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, TrainLabels>{{"sent", TrainLabels::kSent},
                                             {"clean", TrainLabels::kClean}},
          CLI::ignore_case));
  cmd->add_flag("--no-report", a->no_report, "write results.csv only");
  cmd->callback([a, &run] { run = [a] { return Run(*a); }; });
}

}  // namespace framescope::evaluation
