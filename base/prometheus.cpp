#include "framescope/base/prometheus.h"

#include <cstdio>

namespace framescope::prometheus {

void LatencyHistogram::Observe(std::uint64_t ns) {
  const double seconds = 1e-9 * static_cast<double>(ns);
  std::size_t b = 0;
  while (b < kBoundsSeconds.size() && seconds > kBoundsSeconds[b]) ++b;
  buckets[b].fetch_add(1, std::memory_order_relaxed);
  sum_ns.fetch_add(ns, std::memory_order_relaxed);
  count.fetch_add(1, std::memory_order_relaxed);
}

void AppendHeader(std::string& out, std::string_view name, std::string_view type,
                  std::string_view help) {
  out.append("# HELP ").append(name).append(" ").append(help);
  out.append("\n# TYPE ").append(name).append(" ").append(type).append("\n");
}

std::string Number(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);  // integers print without a fraction
  return b;
}

std::string LabelValue(std::string_view v) {
  std::string out;
  for (char c : v) {
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    if (c == '\\' || c == '"') out += '\\';
    out += c;
  }
  return out;
}

void AppendHistogram(std::string& out, std::string_view name, std::string_view labels,
                     const LatencyHistogram& h) {
  const std::string sep = labels.empty() ? "" : std::string(labels) + ",";
  const std::string plain = labels.empty() ? "" : "{" + std::string(labels) + "}";
  std::uint64_t cumulative = 0;
  for (std::size_t b = 0; b < h.buckets.size(); ++b) {
    cumulative += h.buckets[b].load(std::memory_order_relaxed);
    char bound[16] = "+Inf";
    if (b < LatencyHistogram::kBoundsSeconds.size())
      std::snprintf(bound, sizeof bound, "%g", LatencyHistogram::kBoundsSeconds[b]);
    out.append(name).append("_bucket{").append(sep).append("le=\"").append(bound);
    out.append("\"} ").append(std::to_string(cumulative)).append("\n");
  }
  out.append(name).append("_sum").append(plain).append(" ");
  out.append(Number(1e-9 * static_cast<double>(h.sum_ns.load(std::memory_order_relaxed))));
  out.append("\n");
  // The count is the +Inf bucket's: read once, so the two always agree.
  out.append(name).append("_count").append(plain).append(" ");
  out.append(std::to_string(cumulative)).append("\n");
}

}  // namespace framescope::prometheus
