#include "report.h"

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "arm.h"
#include "evaluation_files.h"
#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/learning/average_precision.h"

namespace framescope::tools {
namespace {

// Sixteen colours told apart at a glance (gnuplot's own eight repeat for a
// scenario's thirteen methods); method i gets word(colors, i).
constexpr const char* kColors =
    "colors = \"#1f77b4 #ff7f0e #2ca02c #d62728 #9467bd #8c564b #e377c2 #7f7f7f #bcbd22 "
    "#17becf #000000 #aec7e8 #ffbb78 #98df8a #ff9896 #c5b0d5\"\n";

constexpr int kResamples = 1000;

struct Stats {
  double mean = std::nan(""), sd = std::nan("");
  int n = 0;
};

Stats Of(const std::vector<double>& xs) {
  Stats s;
  double sum = 0;
  for (double x : xs)
    if (!std::isnan(x)) {
      sum += x;
      ++s.n;
    }
  if (s.n == 0) return s;
  s.mean = sum / s.n;
  double sq = 0;
  for (double x : xs)
    if (!std::isnan(x)) sq += (x - s.mean) * (x - s.mean);
  s.sd = s.n > 1 ? std::sqrt(sq / (s.n - 1)) : 0;
  return s;
}

std::string F3(double x) {
  if (std::isnan(x)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.3f", x);
  return b;
}
std::string MeanSd(const Stats& s) {
  if (s.n == 0) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.3f ± %.4f", s.mean, s.sd);
  return b;
}
std::string Rate(double r) {
  char b[16];
  std::snprintf(b, sizeof b, "%g%%", 100 * r);
  return b;
}

bool IsFrameScope(const std::string& method) {
  return method.rfind("framescope", 0) == 0;
}

double MeanAp(std::span<const std::vector<learning::Box>> d,
              std::span<const std::vector<learning::Box>> t, const std::vector<int>& classes) {
  double sum = 0;
  int n = 0;
  for (int c : classes) {
    const auto r = learning::AveragePrecision(d, t, c, 0.5f);
    if (!r.defined) continue;
    sum += r.ap;
    ++n;
  }
  return n ? sum / n : std::nan("");
}

// Rows indexed by (method, rate, seed) -> phase -> row.
using Key = std::tuple<std::string, double, std::int64_t>;

struct Index {
  std::map<Key, std::map<int, const ResultRow*>> arms;
  std::vector<std::string> methods;  // in first-seen order
  std::vector<double> rates;
  std::vector<std::int64_t> seeds;
  int phases = 0;
  std::map<int, std::string> phase_names;
};

Index Build(const std::vector<ResultRow>& rows) {
  Index ix;
  std::set<double> rates;
  std::set<std::int64_t> seeds;
  for (const auto& r : rows) {
    ix.arms[{r.method, r.rate, r.seed}][r.phase] = &r;
    if (std::find(ix.methods.begin(), ix.methods.end(), r.method) == ix.methods.end())
      ix.methods.push_back(r.method);
    rates.insert(r.rate);
    seeds.insert(r.seed);
    ix.phases = std::max(ix.phases, r.phase);
    ix.phase_names[r.phase] = r.phase_name;
  }
  ix.rates.assign(rates.begin(), rates.end());
  ix.seeds.assign(seeds.begin(), seeds.end());
  return ix;
}

// A column of one method at one rate over seeds, at phase p.
template <class Get>
Stats Column(const Index& ix, const std::string& m, double rate, int p, Get get) {
  std::vector<double> xs;
  for (auto s : ix.seeds) {
    auto it = ix.arms.find({m, rate, s});
    if (it == ix.arms.end()) continue;
    auto jt = it->second.find(p);
    if (jt != it->second.end()) xs.push_back(get(*jt->second));
  }
  return Of(xs);
}

bool HaveGnuplot() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

std::string Quote(const std::string& s) {
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\\\"") : std::string(1, c);
  return q + "\"";
}

// Writes data and script, runs gnuplot; false when it failed.
bool Plot(const std::string& dir, const std::string& name, const std::string& data,
          const std::string& script) {
  const std::string base = dir + "/plots/" + name;
  std::ofstream(base + ".dat") << data;
  std::ofstream(base + ".gp") << "set terminal pngcairo size 900,560 font 'sans,11'\n"
                              << "set output " << Quote(base + ".png") << "\n"
                              << "set termoption noenhanced\n"
                              << "set datafile separator '\\t'\nset key outside right\n"
                              << "set grid\n"
                              << script;
  const std::string cmd = "gnuplot " + Quote(base + ".gp") + " 2>" + Quote(base + ".log");
  if (std::system(cmd.c_str()) != 0) return false;
  struct stat st {};
  return ::stat((base + ".png").c_str(), &st) == 0 && st.st_size > 0;
}

// "## WHAT after each phase": per rate, a method's mean over seeds after
// each phase, phase 0 being the first model.
template <class Get>
void PhaseTables(std::ostringstream& md, const Index& ix, const std::string& what, Get get) {
  md << "\n## " << what << " after each phase (mean over seeds)\n\n";
  for (double rate : ix.rates) {
    md << "### Rate " << Rate(rate) << "\n\n| method |";
    for (int p = 0; p <= ix.phases; ++p)
      md << " " << p << " " << (ix.phase_names.count(p) ? ix.phase_names.at(p) : "") << " |";
    md << "\n| --- |";
    for (int p = 0; p <= ix.phases; ++p) md << " --- |";
    md << "\n";
    for (const auto& m : ix.methods) {
      if (Column(ix, m, rate, 1, [](const ResultRow& r) { return r.map50; }).n == 0) continue;
      md << "| " << m << " |";
      for (int p = 0; p <= ix.phases; ++p)
        md << " " << F3(Column(ix, m, rate, p, get).mean) << " |";
      md << "\n";
    }
    md << "\n";
  }
}

// "## Diagnostics": what explains a method's picks (docs/evaluation.md,
// "Diagnostics"), mean over seeds and phases; MMD's coefficient of
// variation as its smallest phase (the bar: > 0.05 in every phase).
void DiagnosticsTable(std::ostringstream& md, const Index& ix) {
  md << "\n## Diagnostics (mean over seeds and phases)\n\n"
     << "| rate | method | picks within 2 frames of another | longest run of consecutive picks "
        "| held-out frame to nearest pick, frames | FL-MMD CV, smallest phase | median TNTK | "
        "kappa, min-max |\n"
     << "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (double rate : ix.rates) {
    if (rate >= 1.0) continue;
    for (const auto& m : ix.methods) {
      std::vector<double> near, run, dist, tntk;
      double cv_min = std::nan(""), k_min = std::nan(""), k_max = std::nan("");
      for (auto s : ix.seeds) {
        auto it = ix.arms.find({m, rate, s});
        if (it == ix.arms.end()) continue;
        for (const auto& [p, r] : it->second) {
          if (p == 0) continue;
          if (!std::isnan(r->pick_near_share)) near.push_back(r->pick_near_share);
          run.push_back(static_cast<double>(r->pick_run_max));
          if (!std::isnan(r->heldout_pick_distance)) dist.push_back(r->heldout_pick_distance);
          if (!std::isnan(r->tntk_median)) tntk.push_back(r->tntk_median);
          if (!std::isnan(r->mmd_cv))
            cv_min = std::isnan(cv_min) ? r->mmd_cv : std::min(cv_min, r->mmd_cv);
          if (!std::isnan(r->kappa_min))
            k_min = std::isnan(k_min) ? r->kappa_min : std::min(k_min, r->kappa_min);
          if (!std::isnan(r->kappa_max))
            k_max = std::isnan(k_max) ? r->kappa_max : std::max(k_max, r->kappa_max);
        }
      }
      if (run.empty()) continue;
      char kappa[64];
      std::snprintf(kappa, sizeof kappa, "%.3g-%.3g", k_min, k_max);
      md << "| " << Rate(rate) << " | " << m << " | "
         << (near.empty() ? "-" : std::to_string(std::lround(100 * Of(near).mean)) + "%") << " | "
         << F3(Of(run).mean) << " | " << F3(Of(dist).mean) << " | " << F3(cv_min) << " | "
         << F3(Of(tntk).mean) << " | " << (IsFrameScope(m) ? kappa : "-") << " |\n";
    }
  }
}

}  // namespace

std::vector<std::string> CheckInvariants(const std::vector<ResultRow>& rows,
                                         std::int64_t block_frames) {
  std::vector<std::string> out;
  const Index ix = Build(rows);
  // 1. The same frames: per phase one stream digest and one count.
  bool same = true;
  for (int p = 1; p <= ix.phases; ++p) {
    std::set<std::string> digests;
    for (const auto& r : rows)
      if (r.phase == p) digests.insert(r.stream_digest + "/" + std::to_string(r.frames_streamed));
    if (digests.size() > 1) {
      same = false;
      out.push_back("VIOLATED: phase " + std::to_string(p) + ": arms streamed " +
                    std::to_string(digests.size()) + " different frame sequences");
    }
  }
  if (same) out.push_back("ok: every arm streamed the same frames in every phase");
  // 2. The rate: ceil over selection blocks adds at most a frame a block.
  bool at_rate = true;
  for (const auto& r : rows) {
    if (r.phase == 0) continue;  // the first head: nothing streamed yet
    const double share =
        static_cast<double>(r.frames_selected) / std::max<std::int64_t>(1, r.frames_streamed);
    // Every policy selects exactly ceil(rate * n) of each block (random is
    // block-random): a share off by more than a frame a block is a bug.
    const double blocks = 1 + static_cast<double>(r.frames_streamed) /
                                  static_cast<double>(std::max<std::int64_t>(1, block_frames));
    const double tolerance =
        (blocks + 1) / static_cast<double>(std::max<std::int64_t>(1, r.frames_streamed));
    if (std::abs(share - r.rate) > tolerance) {
      at_rate = false;
      char b[200];
      std::snprintf(b, sizeof b, "VIOLATED: %s rate %g seed %lld phase %d selected %.3f",
                    r.method.c_str(), r.rate, static_cast<long long>(r.seed), r.phase, share);
      out.push_back(b);
    }
  }
  if (at_rate) out.push_back("ok: every arm selected each phase at its stated rate");
  // 3. The 100% arm: the same selections for every method that ran it (their
  // accuracy may differ: each replays by its own ranking).
  bool full_same = true, any_full = false;
  for (auto s : ix.seeds)
    for (int p = 1; p <= ix.phases; ++p) {
      std::set<std::string> seen;
      for (const auto& r : rows)
        if (r.rate == 1.0 && r.seed == s && r.phase == p) {
          any_full = true;
          seen.insert(r.selected_digest);
        }
      if (seen.size() > 1) {
        full_same = false;
        out.push_back("VIOLATED: the 100% arm differs between methods at seed " +
                      std::to_string(s) + ", phase " + std::to_string(p));
      }
    }
  if (any_full && full_same)
    out.push_back("ok: at 100% every method that ran it selected the same frames");
  return out;
}

BootstrapInterval PairedBootstrap(const std::vector<std::vector<std::vector<learning::Box>>>& a,
                                  const std::vector<std::vector<std::vector<learning::Box>>>& b,
                                  const std::vector<std::vector<learning::Box>>& truth,
                                  const std::vector<int>& classes, int resamples,
                                  std::uint64_t seed, const std::vector<int>& units) {
  BootstrapInterval bi;
  const std::size_t pairs = std::min(a.size(), b.size());
  if (pairs == 0 || truth.empty()) return bi;
  double delta = 0;
  for (std::size_t s = 0; s < pairs; ++s)
    delta += MeanAp(a[s], truth, classes) - MeanAp(b[s], truth, classes);
  bi.delta = delta / static_cast<double>(pairs);
  // The units to draw from: each a list of frames.
  std::vector<std::vector<std::size_t>> groups;
  if (units.size() == truth.size()) {
    std::map<int, std::size_t> at;
    for (std::size_t i = 0; i < units.size(); ++i) {
      auto [it, fresh] = at.emplace(units[i], groups.size());
      if (fresh) groups.emplace_back();
      groups[it->second].push_back(i);
    }
  } else {
    for (std::size_t i = 0; i < truth.size(); ++i) groups.push_back({i});
  }
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, groups.size() - 1);
  std::vector<std::size_t> idx;
  std::vector<std::vector<learning::Box>> ra, rb, rt;
  std::vector<double> diffs;
  for (int k = 0; k < resamples; ++k) {
    idx.clear();
    for (std::size_t g = 0; g < groups.size(); ++g)
      for (std::size_t i : groups[pick(rng)]) idx.push_back(i);
    rt.resize(idx.size());
    ra.resize(idx.size());
    rb.resize(idx.size());
    for (std::size_t i = 0; i < idx.size(); ++i) rt[i] = truth[idx[i]];
    double d = 0;
    for (std::size_t s = 0; s < pairs; ++s) {
      for (std::size_t i = 0; i < idx.size(); ++i) {
        ra[i] = a[s][idx[i]];
        rb[i] = b[s][idx[i]];
      }
      d += MeanAp(ra, rt, classes) - MeanAp(rb, rt, classes);
    }
    if (!std::isnan(d)) diffs.push_back(d / static_cast<double>(pairs));
  }
  if (diffs.empty()) return bi;
  std::sort(diffs.begin(), diffs.end());
  auto at = [&](double q) {
    return diffs[std::min(diffs.size() - 1,
                          static_cast<std::size_t>(q * (diffs.size() - 1) + 0.5))];
  };
  bi.low = at(0.025);
  bi.high = at(0.975);
  bi.resamples = static_cast<int>(diffs.size());
  return bi;
}

Status WriteReport(const std::string& dir) {
  std::vector<std::string> classes;
  auto rows = ReadResults(dir + "/results.csv", classes);
  if (!rows.ok()) return rows.status();
  FS_ASSIGN_OR_RETURN(auto validation, ReadValidation(dir + "/validation.json"));
  const Index ix = Build(*rows);
  if (ix.phases == 0) return InvalidArgument(dir + "/results.csv: no rows");
  const int last = ix.phases;
  std::ostringstream md;
  const std::string scenario = rows->front().scenario;
  md << "# Evaluation: " << scenario << "\n\n";
  md << "Methods " << ix.methods.size() << ", rates";
  for (double r : ix.rates) md << " " << Rate(r);
  md << ", seeds " << ix.seeds.size() << ", phases " << ix.phases << ", held-out frames "
     << validation.truth.size() << ". Ground truth: "
     << (validation.truth_source == "dataset"
             ? "the dataset's own boxes"
             : "the oracle's labels on each held-out frame before the phase's condition "
               "(only its crop and flip applied)")
     << (validation.oracle_version.empty() ? "" : "; oracle " + validation.oracle_version)
     << ". AP@50 is the mean over the classes with ground truth (";
  for (std::size_t i = 0; i < classes.size(); ++i) md << (i ? ", " : "") << classes[i];
  md << "), on every phase's held-out frames. FL-MMD reference: "
     << (validation.reference == "source_domain"
             ? "the source domain's frames"
             : "what the daemon uses (valuation.mmd.profile, else valuation.mmd.reference: "
               "the last frames for \"rolling\", the first for \"first\" and framescope:v1)")
     << ".\n\n";

  md << "## Invariants\n\n";
  for (const auto& line : CheckInvariants(*rows, validation.block_frames))
    md << "- " << line << "\n";

  // Table 2: after the last phase.
  md << "\n## AP@50 after the last phase (mean ± sd over seeds)\n\n";
  for (double rate : ix.rates) {
    md << "### Rate " << Rate(rate) << "\n\n| method | AP@50 |";
    for (const auto& c : classes) md << " " << c << " |";
    md << " AP@50 on phases seen | frames selected a phase |\n| --- | --- |";
    for (std::size_t i = 0; i < classes.size(); ++i) md << " --- |";
    md << " --- | --- |\n";
    for (const auto& m : ix.methods) {
      const Stats s = Column(ix, m, rate, last, [](const ResultRow& r) { return r.map50; });
      if (s.n == 0) continue;
      md << "| " << m << " | " << MeanSd(s) << " |";
      for (const auto& c : classes)
        md << " "
           << MeanSd(Column(ix, m, rate, last, [&](const ResultRow& r) { return r.ap50.at(c); }))
           << " |";
      std::vector<double> sel;
      for (int p = 1; p <= ix.phases; ++p)
        sel.push_back(Column(ix, m, rate, p, [](const ResultRow& r) {
                        return static_cast<double>(r.frames_selected);
                      }).mean);
      md << " "
         << MeanSd(Column(ix, m, rate, last, [](const ResultRow& r) { return r.map50_seen; }))
         << " | " << F3(Of(sel).mean) << " |\n";
    }
    md << "\n";
  }

  // Paired bootstrap against the best other method, per rate below 100%.
  md << "## Paired bootstrap: FrameScope variant minus the best other method\n\n"
     << "95% interval of the difference in AP@50 after the last phase, B = " << kResamples
     << " resamples of the " << validation.truth.size()
     << " held-out frames, paired over the same frames and seeds: drawn frame by frame (the "
        "paper's test), and drawn by whole held-out runs ("
     << std::set<int>(validation.units.begin(), validation.units.end()).size()
     << " of them). Neighbouring frames are nearly the same picture, so the second is the "
        "honest one; an interval that crosses 0 means the difference is within the noise.\n\n"
     << "| rate | variant | best other | Δ AP@50 | 95% interval, frames | 95% interval, runs |\n"
        "| --- | --- | --- | --- | --- | --- |\n";
  auto detections = [&](const std::string& m,
                        double rate) -> std::vector<std::vector<std::vector<learning::Box>>> {
    std::vector<std::vector<std::vector<learning::Box>>> out;
    for (auto s : ix.seeds) {
      if (!ix.arms.count({m, rate, s})) continue;
      ArmSpec spec;
      spec.method.name = m;
      spec.rate = rate;
      spec.seed = s;
      auto d = ReadDetections(dir + "/arms/" + spec.Slug() + "/detections.json");
      if (d.ok() && d->size() == validation.truth.size()) out.push_back(std::move(*d));
    }
    return out;
  };
  bool any_bootstrap = false;
  for (double rate : ix.rates) {
    if (rate >= 1.0) continue;
    std::string best;
    double best_ap = -1;
    for (const auto& m : ix.methods) {
      if (IsFrameScope(m)) continue;
      const double ap = Column(ix, m, rate, last, [](const ResultRow& r) { return r.map50; }).mean;
      if (!std::isnan(ap) && ap > best_ap) {
        best_ap = ap;
        best = m;
      }
    }
    if (best.empty()) continue;
    const auto base = detections(best, rate);
    for (const auto& m : ix.methods) {
      if (!IsFrameScope(m)) continue;
      const auto ours = detections(m, rate);
      if (ours.empty() || base.empty()) continue;
      const auto frames =
          PairedBootstrap(ours, base, validation.truth, validation.classes, kResamples, 20251213);
      const auto runs = PairedBootstrap(ours, base, validation.truth, validation.classes,
                                        kResamples, 20251213, validation.units);
      auto interval = [](const BootstrapInterval& bi) {
        return "[" + F3(bi.low) + ", " + F3(bi.high) + "]" +
               (bi.low > 0    ? " above 0"
                : bi.high < 0 ? " below 0"
                              : " crosses 0");
      };
      md << "| " << Rate(rate) << " | " << m << " | " << best << " | " << F3(frames.delta) << " | "
         << interval(frames) << " | " << interval(runs) << " |\n";
      any_bootstrap = true;
    }
  }
  if (!any_bootstrap)
    md << "| - | (needs a FrameScope variant and another method below 100%) | | | | |\n";

  // Fig. 6: after each phase, the mean and each class (the paper reports car).
  PhaseTables(md, ix, "AP@50", [](const ResultRow& r) { return r.map50; });
  if (classes.size() > 1)  // one class: its table is the mean's
    for (const auto& c : classes)
      PhaseTables(md, ix, c + " AP@50", [&](const ResultRow& r) { return r.ap50.at(c); });

  // Fig. 7: against the rate, and the share of the 100% arm.
  md << "## AP@50 after the last phase against the rate\n\n| method |";
  for (double r : ix.rates) md << " " << Rate(r) << " |";
  md << "\n| --- |";
  for (std::size_t i = 0; i < ix.rates.size(); ++i) md << " --- |";
  md << "\n";
  for (const auto& m : ix.methods) {
    md << "| " << m << " |";
    // At 100% every method selects every frame, so any method's 100% arm
    // is this one's (an invariant above) when it was not run itself.
    double full = Column(ix, m, 1.0, last, [](const ResultRow& r) { return r.map50; }).mean;
    for (const auto& other : ix.methods)
      if (std::isnan(full))
        full = Column(ix, other, 1.0, last, [](const ResultRow& r) { return r.map50; }).mean;
    for (double rate : ix.rates) {
      const double ap = Column(ix, m, rate, last, [](const ResultRow& r) { return r.map50; }).mean;
      md << " " << F3(ap);
      if (!std::isnan(full) && full > 0 && rate < 1.0 && !std::isnan(ap))
        md << " (" << static_cast<int>(std::lround(100 * ap / full)) << "% of 100%)";
      md << " |";
    }
    md << "\n";
  }

  // Table 3: bytes per phase.
  md << "\n## Bytes on the wire per phase (mean over phases and seeds, measured)\n\n"
     << "| rate | method | on-vehicle up | on-vehicle down | filter-on-cloud up | "
        "filter-on-cloud down | train-on-cloud up | train-on-cloud down | uplink saved |\n"
     << "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (double rate : ix.rates)
    for (const auto& m : ix.methods) {
      std::vector<double> up, down, fu, fd, tu, td;
      for (auto s : ix.seeds) {
        auto it = ix.arms.find({m, rate, s});
        if (it == ix.arms.end()) continue;
        for (const auto& [p, r] : it->second) {
          if (p == 0) continue;
          up.push_back(static_cast<double>(r->bytes_up));
          down.push_back(static_cast<double>(r->bytes_down));
          fu.push_back(static_cast<double>(r->filter_cloud_bytes_up));
          fd.push_back(static_cast<double>(r->filter_cloud_bytes_down));
          tu.push_back(static_cast<double>(r->train_cloud_bytes_up));
          td.push_back(static_cast<double>(r->train_cloud_bytes_down));
        }
      }
      if (up.empty()) continue;
      const double u = Of(up).mean, f = Of(fu).mean;
      md << "| " << Rate(rate) << " | " << m << " | " << FormatBytes(u) << " | "
         << FormatBytes(Of(down).mean) << " | " << FormatBytes(f) << " | "
         << FormatBytes(Of(fd).mean) << " | " << FormatBytes(Of(tu).mean) << " | "
         << FormatBytes(Of(td).mean) << " | "
         << (f > 0 ? std::to_string(static_cast<int>(std::lround(100 * (1 - u / f)))) + "%" : "-")
         << " |\n";
    }

  DiagnosticsTable(md, ix);

  // Plots.
  std::error_code ec;
  std::filesystem::create_directories(dir + "/plots", ec);
  md << "\n## Plots\n\n";
  if (!HaveGnuplot()) {
    md << "gnuplot is not installed (apt install gnuplot-nox): no plots.\n";
  } else {
    std::vector<std::string> made;
    for (double rate : ix.rates) {
      if (rate >= 1.0) continue;
      std::ostringstream data, plot;
      data << "phase";
      for (const auto& m : ix.methods) data << "\t" << m;
      data << "\n";
      for (int p = 0; p <= ix.phases; ++p) {
        data << p;
        for (const auto& m : ix.methods) {
          const double v = Column(ix, m, rate, p, [](const ResultRow& r) { return r.map50; }).mean;
          data << "\t" << (std::isnan(v) ? "NaN" : F3(v));
        }
        data << "\n";
      }
      const std::string name = "ap-per-phase-r" + F3(rate);
      plot << kColors << "set title "
           << Quote(scenario + ": AP@50 after each phase, rate " + Rate(rate))
           << "\nset xlabel 'phase (0: the first head)'\nset ylabel 'AP@50'\nset xrange [-0.2:"
           << ix.phases + 0.2 << "]\nset xtics 1\nplot for [i=2:" << ix.methods.size() + 1 << "] "
           << Quote(dir + "/plots/" + name + ".dat")
           << " using 1:i with linespoints lw 2 pt i lc rgb word(colors, (i - 2) % 16 + 1) "
              "title columnheader(i)\n";
      if (Plot(dir, name, data.str(), plot.str())) made.push_back(name);
    }
    {
      std::ostringstream data, plot;
      data << "rate";
      for (const auto& m : ix.methods) data << "\t" << m;
      data << "\n";
      for (double rate : ix.rates) {
        data << 100 * rate;
        for (const auto& m : ix.methods) {
          const double v =
              Column(ix, m, rate, last, [](const ResultRow& r) { return r.map50; }).mean;
          data << "\t" << (std::isnan(v) ? "NaN" : F3(v));
        }
        data << "\n";
      }
      plot << kColors << "set title "
           << Quote(scenario + ": AP@50 after the last phase against the rate")
           << "\nset xlabel 'sampling rate (%)'\nset ylabel 'AP@50'\nset logscale x\n"
           << "set xrange [" << 80 * ix.rates.front() << ":125]\n"
           << "plot for [i=2:" << ix.methods.size() + 1 << "] "
           << Quote(dir + "/plots/ap-vs-rate.dat")
           << " using 1:i with linespoints lw 2 pt i lc rgb word(colors, (i - 2) % 16 + 1) "
              "title columnheader(i)\n";
      if (Plot(dir, "ap-vs-rate", data.str(), plot.str())) made.push_back("ap-vs-rate");
    }
    {
      // Uplink and downlink per phase (the paper's Table 3): on-vehicle
      // selection (the first FrameScope method, else the first method) at
      // 10% if the scenario has it, else its lowest rate, against
      // filter-on-cloud and train-on-cloud.
      double rate = ix.rates.front();
      for (double r : ix.rates)
        if (std::abs(r - 0.1) < 1e-9) rate = r;
      std::string shown = ix.methods.front();
      for (const auto& m : ix.methods)
        if (IsFrameScope(m)) {
          shown = m;
          break;
        }
      auto mib = [&](int p, std::int64_t ResultRow::*field) {
        return F3(Column(ix, shown, rate, p, [&](const ResultRow& r) {
                    return static_cast<double>(r.*field) / (1 << 20);
                  }).mean);
      };
      std::ostringstream data, plot;
      data << "phase\ton-vehicle (" << shown << ") up\tfilter-on-cloud up\ttrain-on-cloud up"
           << "\ton-vehicle down\tfilter-on-cloud down\ttrain-on-cloud down\n";
      for (int p = 1; p <= ix.phases; ++p)
        data << p << "\t" << mib(p, &ResultRow::bytes_up) << "\t"
             << mib(p, &ResultRow::filter_cloud_bytes_up) << "\t"
             << mib(p, &ResultRow::train_cloud_bytes_up) << "\t" << mib(p, &ResultRow::bytes_down)
             << "\t" << mib(p, &ResultRow::filter_cloud_bytes_down) << "\t"
             << mib(p, &ResultRow::train_cloud_bytes_down) << "\n";
      plot << "set title " << Quote(scenario + ": bytes per phase at rate " + Rate(rate))
           << "\nset xlabel 'phase'\nset ylabel 'MiB'\nset style data histograms\n"
           << "set style fill solid 0.8 border -1\nset boxwidth 0.9\nset logscale y\n"
           << "plot for [i=2:7] " << Quote(dir + "/plots/uplink.dat")
           << " using i:xtic(1) title columnheader(i)\n";
      if (Plot(dir, "uplink", data.str(), plot.str())) made.push_back("uplink");
    }
    for (const auto& name : made) md << "![" << name << "](plots/" << name << ".png)\n\n";
    if (made.empty()) md << "gnuplot failed: see plots/*.log.\n";
  }
  return WriteFileDurably(dir + "/report.md", md.str());
}

}  // namespace framescope::tools
