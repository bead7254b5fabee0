#include "kernel_statistics.h"

#include <sys/stat.h>

#include <chrono>
#include <cstdio>

#include "framescope/journal/log.h"

namespace framescope::pipeline::internal {

using namespace framescope::journal;  // Log, priorities

std::string KernelFeatureIdentity(const config::ValuationConfig& valuation,
                                  const valuation::Backbone& backbone, std::size_t kernel_dim) {
  const config::BackboneConfig& b = valuation.backbone;
  auto number = [](double x) {
    char text[32];
    std::snprintf(text, sizeof text, "%.9g", x);
    return std::string(text);
  };
  std::string id =
      valuation.kernel == config::KernelFeature::kHeadGradient ? "head-gradient" : "pooled";
  id += " model=" + backbone.model_path();
  struct stat st {};
  if (::stat(backbone.model_path().c_str(), &st) == 0)
    id += " size=" + std::to_string(st.st_size) + " mtime=" + std::to_string(st.st_mtim.tv_sec) +
          "." + std::to_string(st.st_mtim.tv_nsec);
  id += " output=" + b.output + " input=" + std::to_string(b.input_width) + "x" +
        std::to_string(b.input_height) + " mean=";
  for (std::size_t k = 0; k < b.mean.size(); ++k) id += (k ? "/" : "") + number(b.mean[k]);
  id += " scale=" + number(b.scale) + " swap_rb=" + (b.swap_rb ? "1" : "0") +
        " width=" + std::to_string(kernel_dim);
  return id;
}

Status RestoreKernelStatistics(store::Store& store, const std::string& feature,
                               valuation::TemporalScorer& scorer) {
  auto saved = store.LoadStatistics();
  if (!saved.ok()) {
    if (saved.status().code() == Code::kNotFound) return Status::Ok();  // a first start
    if (saved.status().code() != Code::kCorrupt) return saved.status();
    Log(kWarning, "valuation: ignoring the saved kernel statistics (%s); the scorer settles afresh",
        saved.status().message().c_str());
    return Status::Ok();
  }
  if (saved->feature != feature) {
    Log(kNotice,
        "valuation: the saved kernel statistics belong to another kernel feature (%s; this one "
        "is %s); the scorer settles afresh",
        saved->feature.c_str(), feature.c_str());
    return Status::Ok();
  }
  valuation::KernelStatistics statistics;
  statistics.frames = saved->frames;
  statistics.mean = std::move(saved->mean);
  statistics.var = std::move(saved->var);
  if (Status s = scorer.RestoreStatistics(statistics); !s.ok()) {
    Log(kWarning, "%s; the scorer settles afresh", s.message().c_str());
    return Status::Ok();
  }
  const auto now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
  Log(kInfo, "valuation: restored the kernel statistics of %llu frames, saved %lld s ago",
      static_cast<unsigned long long>(saved->frames),
      static_cast<long long>((now_ms - saved->saved_at_ms) / 1000));
  return Status::Ok();
}

}  // namespace framescope::pipeline::internal
