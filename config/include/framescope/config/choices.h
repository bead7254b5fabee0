// The configuration's choice keys as enums: parsed once, here, from the names
// users write in framescope.toml, so no other module compares strings.
//
//   config::Name(config::Pace::kMax)         -> "max"
//   config::ParseChoice<config::Pace>("max") -> Pace::kMax
//   config::ChoiceList<config::Pace>()       -> "\"native\" | \"max\""
//
// Each enum's values are numbered from 0 in the order of its kNames
// (tests/config/choices_test.cpp checks that every name round-trips).
// Thread-safety: constants only.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace framescope::config {

// The names of enum E's values, in the order of its enumerators.
template <typename E>
struct Choices;

// camera.pace: "native" holds a file to its own frame rate; "max" lets it
// run as fast as valuation takes frames.
enum class Pace { kNative, kMax };
template <>
struct Choices<Pace> {
  static constexpr std::array<std::string_view, 2> kNames = {"native", "max"};
};

// camera.at_end: what a file source does at its end.
enum class AtEnd { kExit, kIdle, kLoop };
template <>
struct Choices<AtEnd> {
  static constexpr std::array<std::string_view, 3> kNames = {"exit", "idle", "loop"};
};

// camera.format: the pixel format asked of a V4L2 driver.
enum class CaptureFormat { kAuto, kMjpeg, kYuyv, kNv12 };
template <>
struct Choices<CaptureFormat> {
  static constexpr std::array<std::string_view, 4> kNames = {"auto", "mjpeg", "yuyv", "nv12"};
};

// valuation.dynamics: the paper's Eq. 6 on the raw trace, or on the value.
enum class Dynamics { kPaper, kValue };
template <>
struct Choices<Dynamics> {
  static constexpr std::array<std::string_view, 2> kNames = {"paper", "value"};
};

// valuation.features: kernel features standardised by running statistics,
// or as the backbone pools them (release 1).
enum class FeatureScaling { kStandardised, kRaw };
template <>
struct Choices<FeatureScaling> {
  static constexpr std::array<std::string_view, 2> kNames = {"standardised", "raw"};
};

// valuation.kernel: what a frame's kernel feature is.
enum class KernelFeature { kPooled, kHeadGradient };
template <>
struct Choices<KernelFeature> {
  static constexpr std::array<std::string_view, 2> kNames = {"pooled", "head-gradient"};
};

// valuation.kappa_update: kappa = "auto" re-estimated once a block, or a
// running mean per frame (release 1).
enum class KappaUpdate { kBlock, kFrame };
template <>
struct Choices<KappaUpdate> {
  static constexpr std::array<std::string_view, 2> kNames = {"block", "frame"};
};

// valuation.mmd.kernel.
enum class MmdKernel { kRbf, kRff, kLinear };
template <>
struct Choices<MmdKernel> {
  static constexpr std::array<std::string_view, 3> kNames = {"rbf", "rff", "linear"};
};

// valuation.mmd.reference: where FL-MMD's reference set comes from when no
// profile is given.
enum class MmdReferenceSource { kRolling, kFirst };
template <>
struct Choices<MmdReferenceSource> {
  static constexpr std::array<std::string_view, 2> kNames = {"rolling", "first"};
};

// selection.policy.
enum class Policy { kBlockTopk, kThreshold, kRandom, kBlockRandom, kPeriodic, kEvent, kDensity };
template <>
struct Choices<Policy> {
  static constexpr std::array<std::string_view, 7> kNames = {
      "block-topk", "threshold", "random", "block-random", "periodic", "event", "density"};
};

// selection.diversity: how block-topk takes a block's picks.
enum class Diversity { kGap, kLogdet, kStrata };
template <>
struct Choices<Diversity> {
  static constexpr std::array<std::string_view, 3> kNames = {"gap", "logdet", "strata"};
};

// selection.sampling: whether block-topk takes the best-valued frames or
// samples them by their rank in the block.
enum class Sampling { kGreedy, kSoftRank };
template <>
struct Choices<Sampling> {
  static constexpr std::array<std::string_view, 2> kNames = {"greedy", "softrank"};
};

// log.level: syslog's priorities, most important first.
enum class LogLevel { kErr, kWarning, kNotice, kInfo, kDebug };
template <>
struct Choices<LogLevel> {
  static constexpr std::array<std::string_view, 5> kNames = {"err", "warning", "notice", "info",
                                                             "debug"};
};

template <typename E>
constexpr std::span<const std::string_view> ChoiceNames() {
  return Choices<E>::kNames;
}

// REQUIRES: e is one of E's enumerators.
template <typename E>
constexpr std::string_view Name(E e) {
  return Choices<E>::kNames[static_cast<std::size_t>(e)];
}

// The enumerator whose name is `text` exactly; empty when there is none.
template <typename E>
constexpr std::optional<E> ParseChoice(std::string_view text) {
  for (std::size_t i = 0; i < Choices<E>::kNames.size(); ++i)
    if (Choices<E>::kNames[i] == text) return static_cast<E>(i);
  return std::nullopt;
}

// "\"a\" | \"b\" | \"c\"": the names as a message lists them.
std::string ChoiceList(std::span<const std::string_view> names);
template <typename E>
std::string ChoiceList() {
  return ChoiceList(ChoiceNames<E>());
}

}  // namespace framescope::config
