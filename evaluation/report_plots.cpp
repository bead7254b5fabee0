#include "framescope/evaluation/report_plots.h"

#include <sys/stat.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

namespace framescope::evaluation {
namespace {

// Sixteen colours told apart at a glance (gnuplot's own eight repeat for a
// scenario's thirteen methods); method i gets word(colors, i).
constexpr const char* kColors =
    "colors = \"#1f77b4 #ff7f0e #2ca02c #d62728 #9467bd #8c564b #e377c2 #7f7f7f #bcbd22 "
    "#17becf #000000 #aec7e8 #ffbb78 #98df8a #ff9896 #c5b0d5\"\n";

// One line per method, in the index's colours.
constexpr const char* kLinesPerMethod =
    " using 1:i with linespoints lw 2 pt i lc rgb word(colors, (i - 2) % 16 + 1) "
    "title columnheader(i)\n";

bool HaveGnuplot() {
  return std::system("command -v gnuplot >/dev/null 2>&1") == 0;
}

std::string Quote(const std::string& s) {
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\\\"") : std::string(1, c);
  return q + "\"";
}

struct PlotFiles {
  std::string name;    // plots/NAME.{dat,gp,png,log}
  std::string data;    // tab-separated, a header line
  std::string script;  // after the terminal and common settings
};

// Writes data and script, runs gnuplot; false when it failed.
bool Plot(const std::string& dir, const PlotFiles& p) {
  const std::string base = dir + "/plots/" + p.name;
  std::ofstream(base + ".dat") << p.data;
  std::ofstream(base + ".gp") << "set terminal pngcairo size 900,560 font 'sans,11'\n"
                              << "set output " << Quote(base + ".png") << "\n"
                              << "set termoption noenhanced\n"
                              << "set datafile separator '\\t'\nset key outside right\n"
                              << "set grid\n"
                              << p.script;
  const std::string cmd = "gnuplot " + Quote(base + ".gp") + " 2>" + Quote(base + ".log");
  if (std::system(cmd.c_str()) != 0) return false;
  struct stat st {};
  return ::stat((base + ".png").c_str(), &st) == 0 && st.st_size > 0;
}

// The data file's "phase" or "rate" header and one column per method.
std::string MethodHeader(const char* first, const ResultIndex& ix) {
  std::string h = first;
  for (const auto& m : ix.methods) h += "\t" + m;
  return h + "\n";
}

std::string Cell(double v) {
  return std::isnan(v) ? "NaN" : F3(v);
}

// AP@50 after each phase at one rate, a line per method (Fig. 6).
PlotFiles ApPerPhase(const std::string& dir, const std::string& scenario, const ResultIndex& ix,
                     double rate) {
  PlotFiles p;
  p.name = "ap-per-phase-r" + F3(rate);
  std::ostringstream data, plot;
  data << MethodHeader("phase", ix);
  for (int phase = 0; phase <= ix.phases; ++phase) {
    data << phase;
    for (const auto& m : ix.methods) data << "\t" << Cell(MeanAp50(ix, m, rate, phase).mean);
    data << "\n";
  }
  plot << kColors << "set title "
       << Quote(scenario + ": AP@50 after each phase, rate " + Rate(rate))
       << "\nset xlabel 'phase (0: the first head)'\nset ylabel 'AP@50'\nset xrange [-0.2:"
       << ix.phases + 0.2 << "]\nset xtics 1\nplot for [i=2:" << ix.methods.size() + 1 << "] "
       << Quote(dir + "/plots/" + p.name + ".dat") << kLinesPerMethod;
  p.data = data.str();
  p.script = plot.str();
  return p;
}

// AP@50 after the last phase against the rate (Fig. 7).
PlotFiles ApVsRate(const std::string& dir, const std::string& scenario, const ResultIndex& ix) {
  PlotFiles p;
  p.name = "ap-vs-rate";
  std::ostringstream data, plot;
  data << MethodHeader("rate", ix);
  for (double rate : ix.rates) {
    data << 100 * rate;
    for (const auto& m : ix.methods) data << "\t" << Cell(MeanAp50(ix, m, rate, ix.phases).mean);
    data << "\n";
  }
  plot << kColors << "set title "
       << Quote(scenario + ": AP@50 after the last phase against the rate")
       << "\nset xlabel 'sampling rate (%)'\nset ylabel 'AP@50'\nset logscale x\n"
       << "set xrange [" << 80 * ix.rates.front() << ":125]\n"
       << "plot for [i=2:" << ix.methods.size() + 1 << "] " << Quote(dir + "/plots/ap-vs-rate.dat")
       << kLinesPerMethod;
  p.data = data.str();
  p.script = plot.str();
  return p;
}

// Uplink and downlink per phase (the paper's Table 3): on-vehicle selection
// (the first FrameScope method, else the first method) at 10% if the
// scenario has it, else its lowest rate, against filter-on-cloud and
// train-on-cloud.
PlotFiles Uplink(const std::string& dir, const std::string& scenario, const ResultIndex& ix) {
  double rate = ix.rates.front();
  for (double r : ix.rates)
    if (std::abs(r - 0.1) < 1e-9) rate = r;
  std::string shown = ix.methods.front();
  for (const auto& m : ix.methods)
    if (IsFrameScope(m)) {
      shown = m;
      break;
    }
  auto mib = [&](int phase, std::int64_t ResultRow::*field) {
    return F3(Column(ix, shown, rate, phase, [&](const ResultRow& r) {
                return static_cast<double>(r.*field) / (1 << 20);
              }).mean);
  };
  PlotFiles p;
  p.name = "uplink";
  std::ostringstream data, plot;
  data << "phase\ton-vehicle (" << shown << ") up\tfilter-on-cloud up\ttrain-on-cloud up"
       << "\ton-vehicle down\tfilter-on-cloud down\ttrain-on-cloud down\n";
  for (int phase = 1; phase <= ix.phases; ++phase)
    data << phase << "\t" << mib(phase, &ResultRow::bytes_up) << "\t"
         << mib(phase, &ResultRow::filter_cloud_bytes_up) << "\t"
         << mib(phase, &ResultRow::train_cloud_bytes_up) << "\t"
         << mib(phase, &ResultRow::bytes_down) << "\t"
         << mib(phase, &ResultRow::filter_cloud_bytes_down) << "\t"
         << mib(phase, &ResultRow::train_cloud_bytes_down) << "\n";
  plot << "set title " << Quote(scenario + ": bytes per phase at rate " + Rate(rate))
       << "\nset xlabel 'phase'\nset ylabel 'MiB'\nset style data histograms\n"
       << "set style fill solid 0.8 border -1\nset boxwidth 0.9\nset logscale y\n"
       << "plot for [i=2:7] " << Quote(dir + "/plots/uplink.dat")
       << " using i:xtic(1) title columnheader(i)\n";
  p.data = data.str();
  p.script = plot.str();
  return p;
}

}  // namespace

std::string WritePlots(const std::string& dir, const std::string& scenario, const ResultIndex& ix) {
  std::error_code ec;
  std::filesystem::create_directories(dir + "/plots", ec);
  std::string md = "\n## Plots\n\n";
  if (!HaveGnuplot()) return md + "gnuplot is not installed (apt install gnuplot-nox): no plots.\n";
  std::vector<PlotFiles> plots;
  for (double rate : ix.rates)
    if (rate < 1.0) plots.push_back(ApPerPhase(dir, scenario, ix, rate));
  plots.push_back(ApVsRate(dir, scenario, ix));
  plots.push_back(Uplink(dir, scenario, ix));
  bool any = false;
  for (const auto& p : plots)
    if (Plot(dir, p)) {
      md += "![" + p.name + "](plots/" + p.name + ".png)\n\n";
      any = true;
    }
  if (!any) md += "gnuplot failed: see plots/*.log.\n";
  return md;
}

}  // namespace framescope::evaluation
