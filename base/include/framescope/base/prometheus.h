// Prometheus' text exposition format (version 0.0.4), the parts both the
// daemon's textfile and the oracle's /metrics write: a family's HELP and
// TYPE lines, numbers, escaped label values, and latency histograms.
// docs/operations.md lists the families each program exposes.
// Thread-safety: the free functions are reentrant; a LatencyHistogram may be
// observed from any number of threads while another formats it.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <string>
#include <string_view>

namespace framescope::prometheus {

// A latency histogram as Prometheus counts it: per bucket, the observations
// at most its upper bound (kept per bucket here; the exposition makes them
// cumulative), plus their sum. Observe allocates nothing. Every field is a
// relaxed atomic: a histogram is a statistic and orders nothing, and
// fetch_add keeps concurrent observers exact.
struct LatencyHistogram {
  static constexpr std::array<double, 12> kBoundsSeconds = {0.005, 0.01, 0.025, 0.05, 0.1, 0.25,
                                                            0.5,   1,    2.5,   5,    10,  30};
  std::array<std::atomic<std::uint64_t>, kBoundsSeconds.size() + 1> buckets{};  // last: +Inf
  std::atomic<std::uint64_t> sum_ns{0};
  std::atomic<std::uint64_t> count{0};

  void Observe(std::uint64_t ns);
};

// "# HELP name help\n# TYPE name type\n"; type is counter, gauge or histogram.
void AppendHeader(std::string& out, std::string_view name, std::string_view type,
                  std::string_view help);
// A sample value with 17 significant digits (an integral value prints as one).
std::string Number(double v);
// A label value escaped as the format requires (backslash, quote, newline).
std::string LabelValue(std::string_view v);
// The _bucket, _sum and _count samples of one histogram series. `labels` is
// empty or the series' own labels without braces (`vehicle="car-7"`); the
// family's header is the caller's, once for all its series.
void AppendHistogram(std::string& out, std::string_view name, std::string_view labels,
                     const LatencyHistogram& h);

}  // namespace framescope::prometheus
