// The policies of VALUATION.md. The event and density baselines rank by what
// the on-vehicle detector saw (Candidate::objects, object_changes).
#include <algorithm>
#include <cmath>
#include <random>

#include "framescope/valuation/selector.h"

namespace framescope::valuation {
namespace {

// Blocks of N frames; a bounded min-heap keeps the best ceil(rate * N); at
// the block's end they are selected, best first, as far as the budget allows.
// With N = the phase length this is the paper's procedure exactly.
class BlockTopK final : public Selector {
 public:
  // What a block's frames are ranked by.
  enum class Rank { kValue, kObjects, kObjectChanges, kRandom };

  BlockTopK(const config::SelectionConfig& c, Rank rank)
      : rank_(rank),
        rng_(static_cast<std::uint64_t>(c.seed)),
        rate_(c.rate),
        block_(static_cast<std::size_t>(c.block_frames)),
        k_(static_cast<std::size_t>(
            std::ceil(c.rate * static_cast<double>(c.block_frames) - 1e-9))),
        budget_(c) {
    heap_.reserve(k_);
  }

  void Offer(const Candidate& c, std::vector<Decision>& out) override {
    ++in_block_;
    last_time_ = c.stream_time;
    const Candidate ranked = Ranked(c);
    if (!c.eligible || k_ == 0) {
      out.push_back({c.seq, false});
    } else if (heap_.size() < k_) {
      heap_.push_back(ranked);
      std::push_heap(heap_.begin(), heap_.end(), Better);
    } else if (Better(ranked, heap_.front())) {
      // Better than the worst kept frame: that one is out, for good.
      std::pop_heap(heap_.begin(), heap_.end(), Better);
      out.push_back({heap_.back().seq, false});
      heap_.back() = ranked;
      std::push_heap(heap_.begin(), heap_.end(), Better);
    } else {
      out.push_back({c.seq, false});
    }
    if (in_block_ == block_) EndBlock(out);
  }

  void Flush(std::vector<Decision>& out) override { EndBlock(out); }
  std::size_t max_held() const override { return k_; }
  Budget& budget() override { return budget_; }

 private:
  // The candidate with `value` replaced by what this policy ranks by (the
  // selection itself never reads the value after ranking). The random key
  // is drawn for every offered frame: same stream and seed, same picks.
  Candidate Ranked(const Candidate& c) {
    Candidate r = c;
    if (rank_ == Rank::kObjects) r.value = c.objects;
    if (rank_ == Rank::kObjectChanges) r.value = c.object_changes;
    if (rank_ == Rank::kRandom) r.value = uniform_(rng_);
    return r;
  }

  // Used as the heap's "less": the heap's front (its largest element) is then
  // the worst kept candidate. Ties go to the earlier frame, so results do not
  // depend on heap internals.
  static bool Better(const Candidate& a, const Candidate& b) {
    if (a.value != b.value) return a.value > b.value;
    return a.seq < b.seq;
  }

  void EndBlock(std::vector<Decision>& out) {
    // A short last block selects its own share, not a full block's.
    std::size_t take = std::min(
        heap_.size(),
        static_cast<std::size_t>(std::ceil(rate_ * static_cast<double>(in_block_) - 1e-9)));
    std::sort_heap(heap_.begin(), heap_.end(), Better);  // best first
    for (std::size_t i = 0; i < heap_.size(); ++i) {
      const Candidate& c = heap_[i];
      bool selected = i < take && budget_.Allows(last_time_, c.jpeg_bytes);
      if (selected) budget_.Charge(c.jpeg_bytes);
      out.push_back({c.seq, selected});
    }
    heap_.clear();
    in_block_ = 0;
  }

  Rank rank_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  double rate_;
  std::size_t block_, k_;
  std::size_t in_block_ = 0;
  std::chrono::nanoseconds last_time_{0};
  std::vector<Candidate> heap_;
  Budget budget_;
};

// Selects when the value is above the running (1 - rate) quantile of the
// last `quantile_window` values and the rate credit allows it (a share
// token bucket, in the spirit of scikit-activeml's balanced incremental
// quantile filter: selecting less than the rate for a while lets it catch up).
class Threshold final : public Selector {
 public:
  explicit Threshold(const config::SelectionConfig& c)
      : rate_(c.rate), window_(static_cast<std::size_t>(c.quantile_window)), budget_(c) {
    values_.resize(window_);
    scratch_.resize(window_);
    credit_cap_ = std::max(1.0, rate_ * static_cast<double>(window_) / 10);
  }

  void Offer(const Candidate& c, std::vector<Decision>& out) override {
    credit_ = std::min(credit_cap_, credit_ + rate_);
    if (!c.eligible) {
      out.push_back({c.seq, false});
      return;
    }
    bool selected = false;
    // A few values first, so one early frame does not set the bar.
    const std::size_t warm = std::min<std::size_t>(window_, 20);
    if (count_ >= warm && credit_ >= 1.0 && c.value > Quantile() &&
        budget_.Allows(c.stream_time, c.jpeg_bytes)) {
      budget_.Charge(c.jpeg_bytes);
      credit_ -= 1.0;
      selected = true;
    }
    values_[next_] = c.value;
    next_ = (next_ + 1) % window_;
    count_ = std::min(count_ + 1, window_);
    out.push_back({c.seq, selected});
  }
  void Flush(std::vector<Decision>&) override {}
  std::size_t max_held() const override { return 0; }
  Budget& budget() override { return budget_; }

 private:
  double Quantile() {
    std::copy(values_.begin(), values_.begin() + static_cast<std::ptrdiff_t>(count_),
              scratch_.begin());
    auto end = scratch_.begin() + static_cast<std::ptrdiff_t>(count_);
    auto k = static_cast<std::ptrdiff_t>(std::floor((1 - rate_) * static_cast<double>(count_ - 1)));
    std::nth_element(scratch_.begin(), scratch_.begin() + k, end);
    return scratch_[static_cast<std::size_t>(k)];
  }

  double rate_;
  std::size_t window_;
  std::vector<double> values_, scratch_;  // fixed size: window_
  std::size_t next_ = 0, count_ = 0;
  double credit_ = 0, credit_cap_ = 1;
  Budget budget_;
};

class RandomPolicy final : public Selector {
 public:
  explicit RandomPolicy(const config::SelectionConfig& c)
      : rate_(c.rate), rng_(static_cast<std::uint64_t>(c.seed)), budget_(c) {}
  void Offer(const Candidate& c, std::vector<Decision>& out) override {
    bool want = uniform_(rng_) < rate_;  // drawn for every frame: same stream, same picks
    bool selected = want && c.eligible && budget_.Allows(c.stream_time, c.jpeg_bytes);
    if (selected) budget_.Charge(c.jpeg_bytes);
    out.push_back({c.seq, selected});
  }
  void Flush(std::vector<Decision>&) override {}
  std::size_t max_held() const override { return 0; }
  Budget& budget() override { return budget_; }

 private:
  double rate_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  Budget budget_;
};

// Evenly at the rate, starting with the first: frame k when floor(k * rate)
// steps up (every 1 / rate-th frame when that is a whole number; 0.3 takes
// frames 0, 4, 7, 10, ...), so the share is exactly the rate at any rate.
class Periodic final : public Selector {
 public:
  explicit Periodic(const config::SelectionConfig& c) : rate_(c.rate), budget_(c) {}
  void Offer(const Candidate& c, std::vector<Decision>& out) override {
    const auto k = static_cast<double>(offered_++);
    const bool due =
        offered_ == 1 || std::floor(k * rate_ + 1e-9) > std::floor((k - 1) * rate_ + 1e-9);
    bool selected = due && c.eligible && budget_.Allows(c.stream_time, c.jpeg_bytes);
    if (selected) budget_.Charge(c.jpeg_bytes);
    out.push_back({c.seq, selected});
  }
  void Flush(std::vector<Decision>&) override {}
  std::size_t max_held() const override { return 0; }
  Budget& budget() override { return budget_; }

 private:
  double rate_;
  std::uint64_t offered_ = 0;
  Budget budget_;
};

}  // namespace

Result<std::unique_ptr<Selector>> MakeSelector(const config::SelectionConfig& c) {
  if (!(c.rate > 0 && c.rate <= 1)) return InvalidArgument("selection.rate: must be in (0, 1]");
  if (c.policy == "block-topk")
    return std::unique_ptr<Selector>(new BlockTopK(c, BlockTopK::Rank::kValue));
  if (c.policy == "density")
    return std::unique_ptr<Selector>(new BlockTopK(c, BlockTopK::Rank::kObjects));
  if (c.policy == "block-random")
    return std::unique_ptr<Selector>(new BlockTopK(c, BlockTopK::Rank::kRandom));
  if (c.policy == "event")
    return std::unique_ptr<Selector>(new BlockTopK(c, BlockTopK::Rank::kObjectChanges));
  if (c.policy == "threshold") return std::unique_ptr<Selector>(new Threshold(c));
  if (c.policy == "random") return std::unique_ptr<Selector>(new RandomPolicy(c));
  if (c.policy == "periodic") return std::unique_ptr<Selector>(new Periodic(c));
  return InvalidArgument("selection.policy = \"" + c.policy + "\": unknown policy");
}

}  // namespace framescope::valuation
