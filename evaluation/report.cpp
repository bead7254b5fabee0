#include "framescope/evaluation/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/evaluation/arm.h"
#include "framescope/evaluation/evaluation_files.h"
#include "framescope/evaluation/invariants.h"
#include "framescope/evaluation/paired_bootstrap.h"
#include "framescope/evaluation/report_plots.h"
#include "framescope/evaluation/result_index.h"

namespace framescope::evaluation {
namespace {

// What every section reads: the rows, their index and the held-out set.
struct ReportInput {
  std::string dir;
  std::vector<ResultRow> rows;
  std::vector<std::string> classes;  // results.csv's class columns
  ValidationSet validation;
  ResultIndex ix;  // points into rows
  std::string scenario;
  int last = 0;  // the last phase
};

void Header(std::ostringstream& md, const ReportInput& in) {
  const ResultIndex& ix = in.ix;
  const ValidationSet& v = in.validation;
  md << "# Evaluation: " << in.scenario << "\n\n";
  md << "Methods " << ix.methods.size() << ", rates";
  for (double r : ix.rates) md << " " << Rate(r);
  md << ", seeds " << ix.seeds.size() << ", phases " << ix.phases << ", held-out frames "
     << v.truth.size() << ". Ground truth: "
     << (v.truth_source == "dataset"
             ? "the dataset's own boxes"
             : "the oracle's labels on each held-out frame before the phase's condition "
               "(only its crop and flip applied)")
     << (v.oracle_version.empty() ? "" : "; oracle " + v.oracle_version)
     << ". AP@50 is the mean over the classes with ground truth (";
  for (std::size_t i = 0; i < in.classes.size(); ++i) md << (i ? ", " : "") << in.classes[i];
  md << "), on every phase's held-out frames. FL-MMD reference: "
     << (v.reference == "source_domain"
             ? "the source domain's frames"
             : "what the daemon uses (valuation.mmd.profile, else valuation.mmd.reference: "
               "the last frames for \"rolling\", the first for \"first\" and framescope:v1)")
     << ".";
  if (v.pixel_seed != 0)
    md << " Noise and rain: draw " << v.pixel_seed
       << " (framescope-eval run --pixel-seed), not the shipped reports' draw.";
  if (v.train_labels == "clean")
    md << " Training labels: the oracle's on each picked frame before the phase's condition "
          "(framescope-eval run --labels clean), not on the JPEG the vehicle sent.";
  md << "\n\n";
  md << "## Invariants\n\n";
  for (const auto& line : CheckInvariants(in.rows, v.block_frames)) md << "- " << line << "\n";
}

// The paper's Table 2: after the last phase, per rate.
void FinalTable(std::ostringstream& md, const ReportInput& in) {
  const ResultIndex& ix = in.ix;
  const int last = in.last;
  md << "\n## AP@50 after the last phase (mean ± sd over seeds)\n\n";
  for (double rate : ix.rates) {
    md << "### Rate " << Rate(rate) << "\n\n| method | AP@50 |";
    for (const auto& c : in.classes) md << " " << c << " |";
    md << " AP@50 on phases seen | frames selected a phase |\n| --- | --- |";
    for (std::size_t i = 0; i < in.classes.size(); ++i) md << " --- |";
    md << " --- | --- |\n";
    for (const auto& m : ix.methods) {
      const Stats s = MeanAp50(ix, m, rate, last);
      if (s.n == 0) continue;
      md << "| " << m << " | " << MeanSd(s) << " |";
      for (const auto& c : in.classes)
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
}

// Every seed's detections of the held-out frames for one method and rate
// (arms/SLUG/detections.json); seeds without a complete file are left out.
std::vector<FrameDetections> Detections(const ReportInput& in, const std::string& method,
                                        double rate) {
  std::vector<FrameDetections> out;
  for (auto s : in.ix.seeds) {
    if (!in.ix.arms.count({method, rate, s})) continue;
    ArmSpec spec;
    spec.method.name = method;
    spec.rate = rate;
    spec.seed = s;
    auto d = ReadDetections(in.dir + "/arms/" + spec.Slug() + "/detections.json");
    if (d.ok() && d->size() == in.validation.truth.size()) out.push_back(std::move(*d));
  }
  return out;
}

// The best method that is not FrameScope's at `rate`, by mean AP@50 after
// the last phase; empty if none ran.
std::string BestBaseline(const ReportInput& in, double rate) {
  std::string best;
  double best_ap = -1;
  for (const auto& m : in.ix.methods) {
    if (IsFrameScope(m)) continue;
    const double ap = MeanAp50(in.ix, m, rate, in.last).mean;
    if (!std::isnan(ap) && ap > best_ap) {
      best_ap = ap;
      best = m;
    }
  }
  return best;
}

// The end of a paired-bootstrap row: `ours` minus `base`, the difference
// and its 95% intervals drawn frame by frame and by whole held-out runs.
void IntervalCells(std::ostringstream& md, const ReportInput& in,
                   const std::vector<FrameDetections>& ours,
                   const std::vector<FrameDetections>& base) {
  const ValidationSet& v = in.validation;
  const auto frames =
      PairedBootstrap(ours, base, v.truth, v.classes, kReportResamples, kReportBootstrapSeed);
  const auto runs = PairedBootstrap(ours, base, v.truth, v.classes, kReportResamples,
                                    kReportBootstrapSeed, v.units);
  md << " | " << F3(frames.delta) << " | " << IntervalText(frames) << " | " << IntervalText(runs)
     << " |\n";
}

// One row of a paired-bootstrap table: `method` minus `against` (whose
// detections the caller read once for the rate) at `rate`; false when
// either has no detections.
bool BootstrapRow(std::ostringstream& md, const ReportInput& in, double rate,
                  const std::string& method, const std::string& against,
                  const std::vector<FrameDetections>& base) {
  const auto ours = Detections(in, method, rate);
  if (ours.empty() || base.empty()) return false;
  md << "| " << Rate(rate) << " | " << method << " | " << against;
  IntervalCells(md, in, ours, base);
  return true;
}

// Each FrameScope variant against the best other method, per rate below
// 100%; then each other variant against the default, `framescope:paper`,
// when it ran: what a variant changes, measured as the baselines are.
void BootstrapTable(std::ostringstream& md, const ReportInput& in) {
  const ValidationSet& v = in.validation;
  auto header = [](const char* against) {
    return std::string("| rate | variant | ") + against +
           " | Δ AP@50 | 95% interval, frames | 95% interval, runs |\n"
           "| --- | --- | --- | --- | --- | --- |\n";
  };
  md << "## Paired bootstrap: FrameScope variant minus the best other method\n\n"
     << "95% interval of the difference in AP@50 after the last phase, B = " << kReportResamples
     << " resamples of the " << v.truth.size()
     << " held-out frames, paired over the same frames and seeds: drawn frame by frame (the "
        "paper's test), and drawn by whole held-out runs ("
     << std::set<int>(v.units.begin(), v.units.end()).size()
     << " of them). Neighbouring frames are nearly the same picture, so the second is the "
        "honest one; an interval that crosses 0 means the difference is within the noise.\n\n"
     << header("best other");
  bool any = false;
  for (double rate : in.ix.rates) {
    if (rate >= 1.0) continue;
    const std::string best = BestBaseline(in, rate);
    if (best.empty()) continue;
    const auto base = Detections(in, best, rate);
    for (const auto& m : in.ix.methods)
      if (IsFrameScope(m)) any = BootstrapRow(md, in, rate, m, best, base) || any;
  }
  if (!any) md << "| - | (needs a FrameScope variant and another method below 100%) | | | | |\n";

  const std::string kDefault = "framescope:paper";
  if (std::find(in.ix.methods.begin(), in.ix.methods.end(), kDefault) == in.ix.methods.end())
    return;
  std::ostringstream rows;
  for (double rate : in.ix.rates) {
    if (rate >= 1.0) continue;
    const auto base = Detections(in, kDefault, rate);
    for (const auto& m : in.ix.methods)
      if (IsFrameScope(m) && m != kDefault) BootstrapRow(rows, in, rate, m, kDefault, base);
  }
  if (rows.str().empty()) return;
  md << "\n## Paired bootstrap: FrameScope variant minus the default\n\n"
     << "The same test against `" << kDefault
     << "` (the daemon's default valuation and selection): what each variant changes.\n\n"
     << header("against") << rows.str();
}

// What labelling every frame adds over the best other method's frames, per
// rate below 100%, by the same paired bootstrap: the room a selection has to
// pass that method by the information in its frames (docs/evaluation.md,
// "Headroom"). A selection can still pass the 100% arm, by training better
// on fewer frames, so this is a reading, not a bound.
void HeadroomTable(std::ostringstream& md, const ReportInput& in) {
  std::string full_method;
  std::vector<FrameDetections> full;
  for (const auto& m : in.ix.methods) {
    full = Detections(in, m, 1.0);
    if (!full.empty()) {
      full_method = m;
      break;
    }
  }
  if (full.empty()) return;
  md << "\n## Headroom: every frame minus the best other method\n\n"
     << "The 100% arm (" << full_method
     << " at 100%: every method labels every frame there) minus the best other method at each "
        "rate, paired as above. Where the interval by runs crosses 0, every frame's labels "
        "are not shown to teach more than that method's, and no selection can be shown above "
        "it by the information in its frames alone.\n\n"
     << "| rate | best other | Δ AP@50, 100% minus it | 95% interval, frames | 95% interval, "
        "runs |\n| --- | --- | --- | --- | --- |\n";
  for (double rate : in.ix.rates) {
    if (rate >= 1.0) continue;
    const std::string best = BestBaseline(in, rate);
    if (best.empty()) continue;
    const auto base = Detections(in, best, rate);
    if (base.empty()) continue;
    md << "| " << Rate(rate) << " | " << best;
    IntervalCells(md, in, full, base);
  }
}

// "## WHAT after each phase" (Fig. 6): per rate, a method's mean over seeds
// after each phase, phase 0 being the first model.
template <class Get>
void PhaseTables(std::ostringstream& md, const ResultIndex& ix, const std::string& what, Get get) {
  md << "\n## " << what << " after each phase (mean over seeds)\n\n";
  for (double rate : ix.rates) {
    md << "### Rate " << Rate(rate) << "\n\n| method |";
    for (int p = 0; p <= ix.phases; ++p)
      md << " " << p << " " << (ix.phase_names.count(p) ? ix.phase_names.at(p) : "") << " |";
    md << "\n| --- |";
    for (int p = 0; p <= ix.phases; ++p) md << " --- |";
    md << "\n";
    for (const auto& m : ix.methods) {
      if (MeanAp50(ix, m, rate, 1).n == 0) continue;
      md << "| " << m << " |";
      for (int p = 0; p <= ix.phases; ++p)
        md << " " << F3(Column(ix, m, rate, p, get).mean) << " |";
      md << "\n";
    }
    md << "\n";
  }
}

// Fig. 7: against the rate, with the share of the 100% arm.
void RateTable(std::ostringstream& md, const ReportInput& in) {
  const ResultIndex& ix = in.ix;
  md << "## AP@50 after the last phase against the rate\n\n| method |";
  for (double r : ix.rates) md << " " << Rate(r) << " |";
  md << "\n| --- |";
  for (std::size_t i = 0; i < ix.rates.size(); ++i) md << " --- |";
  md << "\n";
  for (const auto& m : ix.methods) {
    md << "| " << m << " |";
    // At 100% every method selects every frame, so any method's 100% arm
    // is this one's (an invariant) when it was not run itself.
    double full = MeanAp50(ix, m, 1.0, in.last).mean;
    for (const auto& other : ix.methods)
      if (std::isnan(full)) full = MeanAp50(ix, other, 1.0, in.last).mean;
    for (double rate : ix.rates) {
      const double ap = MeanAp50(ix, m, rate, in.last).mean;
      md << " " << F3(ap);
      if (!std::isnan(full) && full > 0 && rate < 1.0 && !std::isnan(ap))
        md << " (" << static_cast<int>(std::lround(100 * ap / full)) << "% of 100%)";
      md << " |";
    }
    md << "\n";
  }
}

// The paper's Table 3: bytes per phase, with what filter-on-cloud and
// train-on-cloud would have sent.
void BytesTable(std::ostringstream& md, const ResultIndex& ix) {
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
}

// "## Diagnostics": what explains a method's picks (docs/evaluation.md,
// "Diagnostics"), mean over seeds and phases; MMD's coefficient of
// variation as its smallest phase (the bar: > 0.05 in every phase).
void DiagnosticsTable(std::ostringstream& md, const std::vector<ResultRow>& rows,
                      const ResultIndex& ix) {
  // What the picks' labels hold: only for runs that measured it (a
  // results.csv from before 2026-12-24 has NaN there), so that such a run's
  // report reads as it did.
  const bool labels = std::any_of(rows.begin(), rows.end(), [](const ResultRow& r) {
    return !std::isnan(r.pick_boxes_mean) || !std::isnan(r.pick_empty_share);
  });
  md << "\n## Diagnostics (mean over seeds and phases)\n\n"
     << "| rate | method | picks within 2 frames of another | longest run of consecutive picks "
        "| held-out frame to nearest pick, frames | "
     << (labels ? "boxes a pick | picks with no box, most in a phase | " : "")
     << "FL-MMD CV, smallest phase | median TNTK | kappa, min-max |\n"
     << "| --- | --- | --- | --- | --- | " << (labels ? "--- | --- | " : "")
     << "--- | --- | --- |\n";
  for (double rate : ix.rates) {
    if (rate >= 1.0) continue;
    for (const auto& m : ix.methods) {
      std::vector<double> near, run, dist, tntk, boxes;
      std::map<int, std::vector<double>> empty;  // phase -> each seed's share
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
          if (!std::isnan(r->pick_boxes_mean)) boxes.push_back(r->pick_boxes_mean);
          if (!std::isnan(r->pick_empty_share)) empty[p].push_back(r->pick_empty_share);
          if (!std::isnan(r->mmd_cv))
            cv_min = std::isnan(cv_min) ? r->mmd_cv : std::min(cv_min, r->mmd_cv);
          if (!std::isnan(r->kappa_min))
            k_min = std::isnan(k_min) ? r->kappa_min : std::min(k_min, r->kappa_min);
          if (!std::isnan(r->kappa_max))
            k_max = std::isnan(k_max) ? r->kappa_max : std::max(k_max, r->kappa_max);
        }
      }
      if (run.empty()) continue;
      // The phase where most picks carry no box (a dark phase's empty
      // labels teach the head that there is nothing to see).
      double empty_max = std::nan("");
      for (const auto& [p, shares] : empty)
        empty_max = std::isnan(empty_max) ? Of(shares).mean : std::max(empty_max, Of(shares).mean);
      char kappa[64];
      std::snprintf(kappa, sizeof kappa, "%.3g-%.3g", k_min, k_max);
      md << "| " << Rate(rate) << " | " << m << " | "
         << (near.empty() ? "-" : std::to_string(std::lround(100 * Of(near).mean)) + "%") << " | "
         << F3(Of(run).mean) << " | " << F3(Of(dist).mean) << " | ";
      if (labels)
        md << F3(Of(boxes).mean) << " | "
           << (std::isnan(empty_max) ? "-" : std::to_string(std::lround(100 * empty_max)) + "%")
           << " | ";
      md << F3(cv_min) << " | " << F3(Of(tntk).mean) << " | " << (IsFrameScope(m) ? kappa : "-")
         << " |\n";
    }
  }
}

}  // namespace

Status WriteReport(const std::string& dir) {
  ReportInput in;
  in.dir = dir;
  FS_ASSIGN_OR_RETURN(in.rows, ReadResults(dir + "/results.csv", in.classes));
  FS_ASSIGN_OR_RETURN(in.validation, ReadValidation(dir + "/validation.json"));
  in.ix = IndexResults(in.rows);
  if (in.ix.phases == 0) return InvalidArgument(dir + "/results.csv: no rows");
  in.last = in.ix.phases;
  in.scenario = in.rows.front().scenario;

  std::ostringstream md;
  Header(md, in);
  FinalTable(md, in);
  BootstrapTable(md, in);
  HeadroomTable(md, in);
  PhaseTables(md, in.ix, "AP@50", [](const ResultRow& r) { return r.map50; });
  if (in.classes.size() > 1)  // one class: its table is the mean's
    for (const auto& c : in.classes)
      PhaseTables(md, in.ix, c + " AP@50", [&](const ResultRow& r) { return r.ap50.at(c); });
  RateTable(md, in);
  BytesTable(md, in.ix);
  DiagnosticsTable(md, in.rows, in.ix);
  md << WritePlots(dir, in.scenario, in.ix);
  return WriteFileDurably(dir + "/report.md", md.str());
}

}  // namespace framescope::evaluation
