// Sizes and durations for people (log lines, framescopectl, reports): one
// set of formatters so that every place says "12.3 MiB" and "4 min" alike.
// Machine-readable output (JSON, metrics, CSV) keeps plain numbers.
// Thread-safety: pure functions.
#pragma once

#include <string>

namespace framescope {

// "512 B", "1.5 KiB", "12.3 MiB", "2.0 GiB", "1.1 TiB" (powers of 1024, as
// config::ParseByteSize reads them back). Negative or NaN: "0 B".
std::string FormatBytes(double bytes);

// `v` with `decimals` digits after the point ("0.620" for 3): printf's
// "%.*f", for mAP figures and loads in messages.
std::string FormatFixed(double v, int decimals);

// "35 s" below 2 minutes, "4 min" below 2 hours, then "2.5 h".
// Negative or NaN: "0 s".
std::string FormatDuration(double seconds);

}  // namespace framescope
