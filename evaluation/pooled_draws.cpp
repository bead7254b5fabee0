#include "framescope/evaluation/pooled_draws.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "framescope/base/durable_file.h"
#include "framescope/evaluation/arm.h"
#include "framescope/evaluation/evaluation_files.h"
#include "framescope/evaluation/paired_bootstrap.h"
#include "framescope/evaluation/result_index.h"

namespace framescope::evaluation {
namespace {

struct Draw {
  std::string dir;
  ValidationSet validation;
  std::vector<ResultRow> rows;
  ResultIndex ix;  // points into rows
};

// One method at one rate: per draw, every common seed's detections.
using DrawDetections = std::vector<std::vector<FrameDetections>>;  // [draw][seed]

std::string DetectionsPath(const Draw& d, const std::string& method, double rate,
                           std::int64_t seed) {
  ArmSpec spec;
  spec.method.name = method;
  spec.rate = rate;
  spec.seed = seed;
  return d.dir + "/arms/" + spec.Slug() + "/detections.json";
}

Result<FrameDetections> ArmDetections(const Draw& d, const std::string& method, double rate,
                                      std::int64_t seed) {
  const std::string path = DetectionsPath(d, method, rate, seed);
  FS_ASSIGN_OR_RETURN(auto det, ReadDetections(path));
  if (det.size() != d.validation.truth.size())
    return InvalidArgument(path + ": " + std::to_string(det.size()) + " frames, validation.json " +
                           std::to_string(d.validation.truth.size()));
  return det;
}

// The seeds at which every draw ran `method` at `rate` and kept its boxes
// (a file that is there but broken is an error when it is read, not left out).
std::vector<std::int64_t> CommonSeeds(const std::vector<Draw>& draws, const std::string& method,
                                      double rate) {
  std::vector<std::int64_t> seeds;
  for (auto s : draws.front().ix.seeds) {
    bool everywhere = true;
    for (const auto& d : draws)
      everywhere = everywhere && d.ix.arms.count({method, rate, s}) &&
                   std::filesystem::exists(DetectionsPath(d, method, rate, s));
    if (everywhere) seeds.push_back(s);
  }
  return seeds;
}

Result<DrawDetections> Load(const std::vector<Draw>& draws, const std::string& method, double rate,
                            const std::vector<std::int64_t>& seeds) {
  DrawDetections out(draws.size());
  for (std::size_t k = 0; k < draws.size(); ++k)
    for (auto s : seeds) {
      FS_ASSIGN_OR_RETURN(auto det, ArmDetections(draws[k], method, rate, s));
      out[k].push_back(std::move(det));
    }
  return out;
}

// The draws' held-out sets end to end: a seed's detections, and the truth
// and run of every frame (the same runs in every draw, so a resampled run
// brings its frames of every draw).
std::vector<FrameDetections> Pooled(const DrawDetections& per_draw) {
  std::vector<FrameDetections> out(per_draw.front().size());
  for (const auto& draw : per_draw)
    for (std::size_t s = 0; s < draw.size(); ++s)
      out[s].insert(out[s].end(), draw[s].begin(), draw[s].end());
  return out;
}

double MeanOverSeeds(const std::vector<FrameDetections>& seeds, const FrameDetections& truth,
                     const std::vector<int>& classes) {
  double sum = 0;
  for (const auto& det : seeds) sum += HeldOutAp50(det, truth, classes);
  return seeds.empty() ? std::nan("") : sum / static_cast<double>(seeds.size());
}

std::string Interval(const BootstrapInterval& bi) {
  return F3(bi.delta) + " " + IntervalText(bi);
}

// The same held-out frames with the same truth: what differs between two
// draws of one scenario is only the pixels the heads saw.
bool SameHeldOut(const ValidationSet& a, const ValidationSet& b) {
  auto same_box = [](const learning::Box& x, const learning::Box& y) {
    return x.class_id == y.class_id && x.score == y.score && x.x1 == y.x1 && x.y1 == y.y1 &&
           x.x2 == y.x2 && x.y2 == y.y2;
  };
  if (a.scenario != b.scenario || a.classes != b.classes || a.phases != b.phases ||
      a.units != b.units || a.truth.size() != b.truth.size())
    return false;
  for (std::size_t i = 0; i < a.truth.size(); ++i)
    if (!std::equal(a.truth[i].begin(), a.truth[i].end(), b.truth[i].begin(), b.truth[i].end(),
                    same_box))
      return false;
  return true;
}

Result<std::vector<Draw>> ReadDraws(const std::vector<std::string>& runs) {
  if (runs.size() < 2) return InvalidArgument("pool: needs runs of at least two draws");
  std::vector<Draw> draws;
  std::set<std::uint64_t> seen;
  for (const auto& run : runs) {
    Draw d;
    d.dir = run;
    FS_ASSIGN_OR_RETURN(d.validation, ReadValidation(run + "/validation.json"));
    if (!seen.insert(d.validation.pixel_seed).second)
      return InvalidArgument("pool: " + run + " is noise and rain draw " +
                             std::to_string(d.validation.pixel_seed) +
                             " again; merge runs of one draw first (framescope-eval merge)");
    if (!draws.empty() && d.validation.train_labels != draws.front().validation.train_labels)
      return InvalidArgument("pool: " + run + " trained on the labels of the frame " +
                             d.validation.train_labels + ", " + runs.front() + " on the " +
                             draws.front().validation.train_labels + " (--labels)");
    if (!draws.empty() && !SameHeldOut(d.validation, draws.front().validation))
      return InvalidArgument("pool: " + run + "/validation.json differs from " + runs.front() +
                             "'s: not the same scenario, held-out frames or ground truth");
    std::vector<std::string> classes;
    FS_ASSIGN_OR_RETURN(d.rows, ReadResults(run + "/results.csv", classes));
    if (d.rows.empty()) return InvalidArgument("pool: " + run + "/results.csv: no rows");
    draws.push_back(std::move(d));
  }
  // Indexed once the vector no longer moves: the index points into rows.
  for (auto& d : draws) d.ix = IndexResults(d.rows);
  return draws;
}

// What the pooled tables read: the draws, their held-out sets end to end,
// and each (method, rate)'s common seeds and pooled AP@50.
struct Pool {
  std::vector<Draw> draws;
  FrameDetections truth;  // every draw's held-out truth, end to end
  std::vector<int> units;
  struct Cell {
    std::vector<std::int64_t> seeds;
    DrawDetections detections;  // [draw][i]: seeds[i]'s, read once
    double pooled = std::nan("");
  };
  std::map<std::pair<std::string, double>, Cell> cells;
};

// A table header's end: a column per draw and `last`, then the separator
// line under all `fixed` + draws + 1 columns.
void DrawColumns(std::ostringstream& md, const Pool& p, std::size_t fixed,
                 const std::string& last) {
  for (const auto& d : p.draws) md << " draw " << d.validation.pixel_seed << " |";
  md << " " << last << " |\n|";
  for (std::size_t k = 0; k < fixed + p.draws.size() + 1; ++k) md << " --- |";
  md << "\n";
}

// AP@50 per method and rate: each draw's, and pooled (filling p.cells).
Status ApTable(std::ostringstream& md, Pool& p) {
  const ValidationSet& v = p.draws.front().validation;
  md << "## AP@50 after the last phase (mean over seeds)\n\n| rate | method | seeds |";
  DrawColumns(md, p, 3, "pooled");
  const ResultIndex& ix = p.draws.front().ix;
  for (double rate : ix.rates)
    for (const auto& m : ix.methods) {
      Pool::Cell c;
      c.seeds = CommonSeeds(p.draws, m, rate);
      if (c.seeds.empty()) continue;
      FS_ASSIGN_OR_RETURN(c.detections, Load(p.draws, m, rate, c.seeds));
      c.pooled = MeanOverSeeds(Pooled(c.detections), p.truth, v.classes);
      md << "| " << Rate(rate) << " | " << m << " | " << c.seeds.size() << " |";
      for (const auto& per_draw : c.detections)
        md << " " << F3(MeanOverSeeds(per_draw, v.truth, v.classes)) << " |";
      md << " " << F3(c.pooled) << " |\n";
      p.cells[{m, rate}] = std::move(c);
    }
  return Status::Ok();
}

// The non-FrameScope method with the highest pooled AP@50 at `rate`.
std::string BestOther(const Pool& p, double rate) {
  std::string best;
  for (const auto& [key, c] : p.cells)
    if (key.second == rate && !IsFrameScope(key.first) &&
        (best.empty() || c.pooled > p.cells.at({best, rate}).pooled))
      best = key.first;
  return best;
}

// Two cells' detections at the seeds both ran in every draw, in the same
// order: what the paired bootstrap compares.
std::pair<DrawDetections, DrawDetections> Paired(const Pool::Cell& x, const Pool::Cell& y) {
  DrawDetections a(x.detections.size()), b(y.detections.size());
  for (std::size_t i = 0; i < x.seeds.size(); ++i) {
    const auto j = std::find(y.seeds.begin(), y.seeds.end(), x.seeds[i]) - y.seeds.begin();
    if (j == static_cast<std::ptrdiff_t>(y.seeds.size())) continue;
    for (std::size_t k = 0; k < a.size(); ++k) {
      a[k].push_back(x.detections[k][i]);
      b[k].push_back(y.detections[k][j]);
    }
  }
  return {std::move(a), std::move(b)};
}

// Each FrameScope variant minus the best other method: pooled, then each
// draw's against the same method, paired by the seeds both ran everywhere.
void DifferenceTable(std::ostringstream& md, const Pool& p) {
  const ValidationSet& v = p.draws.front().validation;
  md << "\n## FrameScope variant minus the best other method (pooled)\n\n"
     << "The best other method is the one with the highest pooled AP@50 at that rate; "
        "95% intervals by whole held-out runs.\n\n| rate | variant | best other | pooled |";
  DrawColumns(md, p, 4, "draws ahead");
  const ResultIndex& ix = p.draws.front().ix;
  for (double rate : ix.rates) {
    const std::string best = rate < 1.0 ? BestOther(p, rate) : "";
    if (best.empty()) continue;
    for (const auto& m : ix.methods) {
      if (!IsFrameScope(m) || !p.cells.count({m, rate})) continue;
      const auto [a, b] = Paired(p.cells.at({m, rate}), p.cells.at({best, rate}));
      if (a.front().empty()) continue;
      const auto pooled = PairedBootstrap(Pooled(a), Pooled(b), p.truth, v.classes,
                                          kReportResamples, kReportBootstrapSeed, p.units);
      md << "| " << Rate(rate) << " | " << m << " | " << best << " | " << Interval(pooled) << " |";
      int ahead = 0;
      for (std::size_t k = 0; k < p.draws.size(); ++k) {
        const auto own = PairedBootstrap(a[k], b[k], v.truth, v.classes, kReportResamples,
                                         kReportBootstrapSeed, v.units);
        md << " " << Interval(own) << " |";
        ahead += own.delta > 0;
      }
      md << " " << ahead << " of " << p.draws.size() << " |\n";
    }
  }
}

}  // namespace

Status WritePooledDraws(const std::vector<std::string>& runs, const std::string& out) {
  Pool p;
  FS_ASSIGN_OR_RETURN(p.draws, ReadDraws(runs));
  const ValidationSet& v = p.draws.front().validation;
  for (std::size_t k = 0; k < p.draws.size(); ++k) {
    p.truth.insert(p.truth.end(), v.truth.begin(), v.truth.end());
    p.units.insert(p.units.end(), v.units.begin(), v.units.end());
  }
  std::ostringstream md;
  md << "# Pooled draws: " << p.draws.front().rows.front().scenario << "\n\n"
     << p.draws.size() << " draws of the scenario's noise and rain (framescope-eval run "
     << "--pixel-seed), the same " << v.truth.size() << " held-out frames in "
     << std::set<int>(v.units.begin(), v.units.end()).size() << " runs under each:";
  for (const auto& d : p.draws) md << " draw " << d.validation.pixel_seed << " (" << d.dir << ")";
  md << ". Pooled: AP@50 over the draws' held-out frames laid end to end (" << p.truth.size()
     << " frames), mean over the seeds every draw ran; the interval draws whole held-out runs, "
        "a run's frames in every draw together, B = "
     << kReportResamples << ". Each draw's own difference and interval beside it.\n\n";
  if (Status s = ApTable(md, p); !s.ok()) return s;
  DifferenceTable(md, p);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) return IoError("pool: cannot create '" + out + "': " + ec.message());
  return WriteFileDurably(out + "/pooled.md", md.str());
}

}  // namespace framescope::evaluation
