// The policies of docs/valuation.md, "Selection under a budget". The event and density baselines
// rank by what the on-vehicle detector saw (Candidate::objects, object_changes).
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>

#include "framescope/valuation/selector.h"

namespace framescope::valuation {
namespace {

// Blocks of N frames; a bounded min-heap keeps the best ceil(rate * N); at
// the block's end they are selected, best first, as far as the budget allows.
// With N = the phase length this is the paper's procedure exactly.
//
// Temporal suppression (min_gap_frames, ranked by value only; the gap g is
// at most N / k - 1, what the block's count leaves room for): the heap
// keeps a pool of the best min(N, k (2g + 1)) instead, enough for k
// picks that are more than g frames apart whatever the values; at the
// block's end the picks are taken greedily, best first, skipping a frame
// within g of one already taken, and topped up with the best skipped frames
// if the block has fewer such frames (a short block). The pool and the
// greedy pass depend only on the block's (value, seq) pairs, not on the
// order they arrived in. Cost per block: O(pool log pool + pool k).
//
// diversity = "logdet" (ranked by value only): the pool is the same, with
// g at least 1, and the greedy pass takes, each time, the candidate that
// adds most to  w * sum(z) + log det(S)  over the picks, where z is the
// value's robust z-score in the pool ((v - median) / (1.4826 MAD)), S the
// Gram matrix of the kernel features and w logdet_value_weight: the greedy
// MAP of a DPP with kernel diag(q) S diag(q), q = exp(w z / 2) (Chen, Zhang
// and Zhou, NeurIPS 2018). The log-determinant gain of a candidate is the
// log of its residual after projecting out the picks' features, kept up to
// date by one incremental Cholesky row per pick. Cost per block:
// O(pool log pool + k pool (d + k)) for features of width d.
//
// diversity = "strata" (ranked by value only): the block is cut into as
// many strata of consecutive frames as it has picks (k, or what a budget
// can grant), and each stratum keeps only its best frame: coverage as
// periodic sampling has it (no held-out frame is more than a stratum from a
// pick), the value choosing inside each stratum. A frame's stratum is its
// position in the block, so the picks follow the stream's order (the
// daemon offers frames in sequence). min_gap_frames does not apply: the
// strata already spread the picks. Memory: k candidates; cost per frame
// O(1), per block O(k log k).
//
// sampling = "softrank" (ranked by value, with gap or logdet): the pool is
// the whole block, and at its end each settled candidate's value is
// replaced by a key  -beta ln(r) + G,  r its rank by value (1 the best), G
// a standard Gumbel variate drawn from (selection.seed, seq). Taking the
// top keys samples the block without replacement, the r-th best with
// weight r^-beta (Kirsch et al., TMLR 2023, "Stochastic Batch
// Acquisition"); gap and logdet then choose among the keys as they would
// among values, logdet with the key itself as the log-quality in place of
// the value's z-score (it is already on a log scale). Rank and G depend on
// the block's (value, seq) pairs only, so the picks still do not depend on
// arrival order. Memory: the block's N candidates (and N x d features with
// logdet); under a budget too, since a rank needs the whole block.
//
// logdet_objects_weight and logdet_changes_weight (logdet, ranked by value):
// the log-quality is the weighted sum of the value's robust z-score and
// those of Candidate::objects and object_changes in the pool, what the
// on-vehicle head saw in the frame. With either above 0 the pool is the
// whole block: the best by value alone would leave out the frames the head
// speaks for. Memory as softrank's.
class BlockTopK final : public Selector {
 public:
  // What a block's frames are ranked by.
  enum class Rank { kValue, kObjects, kObjectChanges, kRandom };

  BlockTopK(const config::SelectionConfig& c, Rank rank, std::size_t kernel_dim)
      : rank_(rank),
        rng_(static_cast<std::uint64_t>(c.seed)),
        rate_(c.rate),
        block_(static_cast<std::size_t>(c.block_frames)),
        k_(static_cast<std::size_t>(
            std::ceil(c.rate * static_cast<double>(c.block_frames) - 1e-9))),
        logdet_(rank == Rank::kValue && c.diversity == config::Diversity::kLogdet),
        strata_(rank == Rank::kValue && c.diversity == config::Diversity::kStrata),
        settling_(rank == Rank::kValue && !strata_),
        dim_(logdet_ ? kernel_dim : 0),
        value_weight_(c.logdet_value_weight),
        objects_weight_(logdet_ ? c.logdet_objects_weight : 0.0),
        changes_weight_(logdet_ ? c.logdet_changes_weight : 0.0),
        softrank_(rank == Rank::kValue && !strata_ && c.sampling == config::Sampling::kSoftRank),
        softrank_beta_(c.softrank_beta),
        seed_(static_cast<std::uint64_t>(c.seed)),
        gap_(rank == Rank::kValue && !strata_ ? EffectiveGap(c.min_gap_frames, block_, k_) : 0),
        whole_block_(softrank_ || objects_weight_ > 0 || changes_weight_ > 0),
        pool_(whole_block_ ? block_ : PoolSize(block_, k_, gap_, logdet_)),
        budget_(c) {
    heap_.reserve(pool_);
    chosen_.reserve(pool_);
    if (strata_) stratum_best_.assign(pool_, std::nullopt);
    if (settling_) unsettled_best_.assign(k_, std::nullopt);
    if (logdet_) {
      features_.assign(pool_ * dim_, 0.0);
      factors_.assign(pool_ * k_, 0.0);
      residual_.assign(pool_, 0.0);
      quality_.assign(pool_, 0.0);
      scratch_.assign(pool_, 0.0);
      blocked_.reserve(pool_);
    }
  }

  void Offer(const Candidate& c, std::vector<Decision>& out) override {
    if (++in_block_ == 1) BeginBlock(c);
    last_time_ = c.stream_time;
    const Candidate ranked = Ranked(c);
    if (!c.eligible || k_ == 0) {
      out.push_back({c.seq, false});
    } else if (strata_) {
      OfferToStratum(ranked, out);
    } else if (settling_ && !ranked.settled) {
      OfferUnsettled(ranked, out);
    } else if (heap_.size() < block_pool_) {
      heap_.push_back({ranked, static_cast<std::uint32_t>(heap_.size())});
      KeepFeature(heap_.back().row, c.feature);
      std::push_heap(heap_.begin(), heap_.end(), BetterHeld);
    } else if (Better(ranked, heap_.front().c)) {
      // Better than the worst kept frame: that one is out, for good; the
      // newcomer takes its feature row.
      std::pop_heap(heap_.begin(), heap_.end(), BetterHeld);
      out.push_back({heap_.back().c.seq, false});
      heap_.back().c = ranked;
      KeepFeature(heap_.back().row, c.feature);
      std::push_heap(heap_.begin(), heap_.end(), BetterHeld);
    } else {
      out.push_back({c.seq, false});
    }
    if (in_block_ == block_) EndBlock(out);
  }

  void Flush(std::vector<Decision>& out) override { EndBlock(out); }
  std::size_t max_held() const override { return pool_ + unsettled_best_.size(); }
  Budget& budget() override { return budget_; }

 private:
  // A kept candidate and its row in features_ (logdet).
  struct Held {
    Candidate c;  // its feature span cleared: the row holds the feature
    std::uint32_t row = 0;
  };

  // The candidate with `value` replaced by what this policy ranks by (the
  // selection itself never reads the value after ranking). The random key
  // is drawn for every offered frame: same stream and seed, same picks.
  Candidate Ranked(const Candidate& c) {
    Candidate r = c;
    r.feature = {};
    if (rank_ == Rank::kObjects) r.value = c.objects;
    if (rank_ == Rank::kObjectChanges) r.value = c.object_changes;
    if (rank_ == Rank::kRandom) r.value = uniform_(rng_);
    if (rank_ != Rank::kValue) r.settled = true;  // only the value is unsettled
    return r;
  }

  void KeepFeature(std::uint32_t row, std::span<const double> f) {
    if (!logdet_) return;
    double* to = features_.data() + static_cast<std::size_t>(row) * dim_;
    if (f.size() == dim_)
      std::copy(f.begin(), f.end(), to);
    else
      std::fill(to, to + dim_, 0.0);  // adds no diversity (selector.h)
  }

  // Used as the heap's "less": the heap's front (its largest element) is then
  // the worst kept candidate. A settled value beats an unsettled one (its
  // scale is another: selector.h); ties go to the earlier frame, so results
  // do not depend on heap internals.
  static bool Better(const Candidate& a, const Candidate& b) {
    if (a.settled != b.settled) return a.settled;
    if (a.value != b.value) return a.value > b.value;
    return a.seq < b.seq;
  }
  static bool BetterHeld(const Held& a, const Held& b) { return Better(a.c, b.c); }

  // The candidates this block holds: pool_, or under a budget enough for
  // the picks it can grant by the block's end, at least one (selector.h).
  // The block's span is guessed from the one before; the first block, with
  // nothing to go by, holds pool_.
  void BeginBlock(const Candidate& first) {
    block_start_ = first.stream_time;
    block_pool_ = pool_;
    if (whole_block_ || !budget_.enabled() || last_span_.count() <= 0) return;
    const std::size_t grant =
        std::clamp<std::size_t>(budget_.Grantable(first.stream_time, last_span_, first.jpeg_bytes),
                                1, std::max<std::size_t>(k_, 1));
    block_pool_ = std::min(pool_, PoolSize(block_, grant, gap_, logdet_));
  }

  // strata: the frame at position in_block_ - 1 of the block competes with
  // its stratum's best so far; the loser is decided at once.
  void OfferToStratum(const Candidate& ranked, std::vector<Decision>& out) {
    Compete(stratum_best_[(in_block_ - 1) * block_pool_ / block_], ranked, out);
  }

  // An unsettled frame (selector.h) competes only with the unsettled frames
  // of its stratum, one of k per block (N / k frames, as strata cut): its
  // value compares with its neighbours' but not with settled values.
  void OfferUnsettled(const Candidate& ranked, std::vector<Decision>& out) {
    Compete(unsettled_best_[(in_block_ - 1) * k_ / block_], ranked, out);
  }

  // `ranked` against a stratum's best so far: the loser is decided at once.
  static void Compete(std::optional<Candidate>& best, const Candidate& ranked,
                      std::vector<Decision>& out) {
    if (!best) {
      best = ranked;
    } else if (Better(ranked, *best)) {
      out.push_back({best->seq, false});
      best = ranked;
    } else {
      out.push_back({ranked.seq, false});
    }
  }

  void EndBlock(std::vector<Decision>& out) {
    if (in_block_ > 0) last_span_ = last_time_ - block_start_;
    if (strata_) {
      // Every stratum's best is a candidate; the usual pass below takes
      // them best first (no gap), so a budget keeps the best of them.
      for (std::optional<Candidate>& best : stratum_best_) {
        if (best) heap_.push_back({*best, 0});
        best.reset();
      }
      std::make_heap(heap_.begin(), heap_.end(), BetterHeld);
    }
    // The unsettled strata's picks: one per stratum that had an unsettled
    // frame, so the block's picks are shared between its unsettled and its
    // settled stretches as their lengths are; the settled take the rest by
    // value (fewer if the block holds fewer settled candidates).
    std::size_t unsettled = 0;
    for (const auto& best : unsettled_best_) unsettled += best.has_value();
    // A short last block selects its own share, not a full block's.
    const std::size_t take = std::min(
        heap_.size() + unsettled,
        static_cast<std::size_t>(std::ceil(rate_ * static_cast<double>(in_block_) - 1e-9)));
    std::sort_heap(heap_.begin(), heap_.end(), BetterHeld);  // best first
    chosen_.assign(heap_.size(), 0);
    const std::size_t settled_take = std::min(take - std::min(unsettled, take), heap_.size());
    // In diversity = "strata" the settled lead heap_ (Better): the pass
    // takes from them alone, and from every candidate only when none is.
    std::size_t ranked = 0;
    while (ranked < heap_.size() && heap_[ranked].c.settled) ++ranked;
    if (ranked == 0) ranked = heap_.size();
    if (softrank_) SampleKeys(ranked);
    std::size_t picked =
        logdet_ ? PickByLogDet(settled_take, ranked) : PickByValue(settled_take, ranked);
    // Too few frames apart (a short block), or too few that add diversity:
    // the best of the rest (settled first).
    for (std::size_t i = 0; i < heap_.size() && picked < settled_take; ++i)
      if (!chosen_[i]) chosen_[i] = 1, ++picked;
    for (std::size_t i = 0; i < heap_.size(); ++i) {
      const Candidate& c = heap_[i].c;
      bool selected = chosen_[i] && budget_.Allows(last_time_, c.jpeg_bytes);
      if (selected) budget_.Charge(c.jpeg_bytes);
      out.push_back({c.seq, selected});
    }
    DecideUnsettled(take - picked, out);
    heap_.clear();
    in_block_ = 0;
  }

  // The best `take` of the unsettled strata's frames (Better), in stratum
  // order; the budget has the last word, after the settled picks. O(k^2)
  // comparisons a block.
  void DecideUnsettled(std::size_t take, std::vector<Decision>& out) {
    for (std::optional<Candidate>& best : unsettled_best_) {
      if (!best) continue;
      std::size_t better = 0;  // strata whose frame beats this one
      for (const auto& other : unsettled_best_) better += other && Better(*other, *best);
      const bool selected = better < take && budget_.Allows(last_time_, best->jpeg_bytes);
      if (selected) budget_.Charge(best->jpeg_bytes);
      out.push_back({best->seq, selected});
    }
    for (std::optional<Candidate>& best : unsettled_best_) best.reset();
  }

  // softrank (see the class comment): heap_[0, n), sorted best first, gets
  // its keys in place of its values, and is sorted again by them.
  void SampleKeys(std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      Candidate& c = heap_[i].c;
      c.value = -softrank_beta_ * std::log(static_cast<double>(i + 1)) + Gumbel(seed_, c.seq);
    }
    std::sort(heap_.begin(), heap_.begin() + static_cast<std::ptrdiff_t>(n),
              [](const Held& a, const Held& b) { return Better(a.c, b.c); });
  }

  // A standard Gumbel variate that depends on (seed, seq) alone: -ln(-ln u)
  // for u uniform in (0, 1) from splitmix64's finaliser.
  static double Gumbel(std::uint64_t seed, std::uint64_t seq) {
    std::uint64_t h = seed * 0x9E3779B97F4A7C15ULL + seq + 0x632BE59BD9B4E019ULL;
    h = (h ^ (h >> 30)) * 0xBF58476D1CE4E5B9ULL;
    h = (h ^ (h >> 27)) * 0x94D049BB133111EBULL;
    h ^= h >> 31;
    const double u = (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53;
    return -std::log(-std::log(u));
  }

  // Best first among heap_[0, n), more than gap_ frames from every pick (no
  // gap: the best take).
  std::size_t PickByValue(std::size_t take, std::size_t n) {
    std::size_t picked = 0;
    for (std::size_t i = 0; i < n && picked < take; ++i) {
      bool near = false;
      for (std::size_t j = 0; j < i && !near; ++j)
        near = chosen_[j] && Distance(heap_[i].c.seq, heap_[j].c.seq) <= gap_;
      if (!near) chosen_[i] = 1, ++picked;
    }
    return picked;
  }

  // The greedy log-determinant pass (see the class comment) over heap_[0,
  // n). heap_ is sorted best first, so ties in the gain go to the better
  // value, then the earlier frame: the pass depends on the pool's contents
  // only.
  std::size_t PickByLogDet(std::size_t take, std::size_t n) {
    if (n == 0) return 0;
    Qualities(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double* f = Feature(i);
      double sq = 0;
      for (std::size_t d = 0; d < dim_; ++d) sq += f[d] * f[d];
      residual_[i] = sq;  // S_ii: nothing picked yet
    }
    blocked_.assign(n, 0);
    std::size_t picked = 0;
    while (picked < take) {
      std::size_t best = n;
      double best_gain = -std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < n; ++i) {
        // A residual this small is a feature the picks already span.
        if (chosen_[i] || blocked_[i] || !(residual_[i] > kMinResidual)) continue;
        const double gain = quality_[i] + std::log(residual_[i]);
        if (gain > best_gain) best_gain = gain, best = i;
      }
      if (best == n) break;
      chosen_[best] = 1;
      // One Cholesky row: every other candidate's residual loses its part
      // along the new pick (Gram-Schmidt in S's inner product).
      const double* fb = Feature(best);
      const double norm = std::sqrt(residual_[best]);
      for (std::size_t i = 0; i < n; ++i) {
        if (chosen_[i] || blocked_[i]) continue;
        const double* fi = Feature(i);
        double dot = 0;
        for (std::size_t d = 0; d < dim_; ++d) dot += fb[d] * fi[d];
        for (std::size_t t = 0; t < picked; ++t)
          dot -= factors_[best * k_ + t] * factors_[i * k_ + t];
        const double e = dot / norm;
        factors_[i * k_ + picked] = e;
        residual_[i] -= e * e;
      }
      if (gap_ > 0)
        for (std::size_t i = 0; i < n; ++i)
          if (!chosen_[i] && Distance(heap_[i].c.seq, heap_[best].c.seq) <= gap_) blocked_[i] = 1;
      ++picked;
    }
    return picked;
  }

  // quality_[0, n): the log-quality of heap_[0, n), the weighted sum of
  // the value's term and the detector's (the class comment). softrank's
  // key is a log-weight already; a value, and each detector count, gets
  // its robust z-score in the pool.
  void Qualities(std::size_t n) {
    if (softrank_) {
      for (std::size_t i = 0; i < n; ++i) quality_[i] = value_weight_ * heap_[i].c.value;
    } else {
      std::fill_n(quality_.begin(), n, 0.0);
      AddZScores(n, value_weight_, [](const Candidate& c) { return c.value; });
    }
    if (objects_weight_ > 0)
      AddZScores(n, objects_weight_,
                 [](const Candidate& c) { return static_cast<double>(c.objects); });
    if (changes_weight_ > 0)
      AddZScores(n, changes_weight_,
                 [](const Candidate& c) { return static_cast<double>(c.object_changes); });
  }

  // quality_[i] += weight * (x_i - median) / (1.4826 MAD) over heap_[0, n),
  // x = of(candidate); when most x are equal (MAD 0), their spread, or none.
  template <typename Of>
  void AddZScores(std::size_t n, double weight, Of of) {
    for (std::size_t i = 0; i < n; ++i) scratch_[i] = of(heap_[i].c);
    const double median = Middle(n);
    for (std::size_t i = 0; i < n; ++i) scratch_[i] = std::abs(of(heap_[i].c) - median);
    double scale = 1.4826 * Middle(n);
    if (!(scale > 0)) {
      double sq = 0;
      for (std::size_t i = 0; i < n; ++i) sq += std::pow(of(heap_[i].c) - median, 2);
      scale = sq > 0 ? std::sqrt(sq / static_cast<double>(n)) : 1.0;
    }
    for (std::size_t i = 0; i < n; ++i) quality_[i] += weight * (of(heap_[i].c) - median) / scale;
  }

  // The middle element of scratch_[0, n) (the upper one of an even count).
  double Middle(std::size_t n) {
    auto mid = scratch_.begin() + static_cast<std::ptrdiff_t>(n / 2);
    std::nth_element(scratch_.begin(), mid, scratch_.begin() + static_cast<std::ptrdiff_t>(n));
    return *mid;
  }

  const double* Feature(std::size_t i) const {
    return features_.data() + static_cast<std::size_t>(heap_[i].row) * dim_;
  }

  static std::uint64_t Distance(std::uint64_t a, std::uint64_t b) { return a > b ? a - b : b - a; }

  // The gap a block's count leaves room for: k picks spaced N / k apart are
  // N / k - 1 frames apart, so a high rate gets a smaller gap (at 50%, every
  // other frame) instead of picks crowding the top-up.
  static std::uint64_t EffectiveGap(std::int64_t gap, std::size_t block, std::size_t k) {
    if (gap <= 0 || k == 0) return 0;
    const std::size_t room = block / k;
    return std::min<std::uint64_t>(static_cast<std::uint64_t>(gap), room > 1 ? room - 1 : 0);
  }

  // Candidates held: k, or enough for k picks gap apart; logdet always has
  // a choice beyond the top k (a gap of at least 1's pool).
  static std::size_t PoolSize(std::size_t block, std::size_t k, std::uint64_t gap, bool logdet) {
    const std::uint64_t g = logdet ? std::max<std::uint64_t>(gap, 1) : gap;
    return g == 0 ? k : std::min<std::size_t>(block, k * (2 * g + 1));
  }

  static constexpr double kMinResidual = 1e-9;

  Rank rank_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  double rate_;
  std::size_t block_, k_;
  bool logdet_;                 // diversity = "logdet" (ranked by value only)
  bool strata_;                 // diversity = "strata" (ranked by value only)
  bool settling_;               // ranked by value, not by strata: unsettled frames by stratum
  std::size_t dim_;             // kernel feature width; 0 without logdet
  double value_weight_;         // logdet_value_weight
  double objects_weight_;       // logdet_objects_weight (logdet only, else 0)
  double changes_weight_;       // logdet_changes_weight (logdet only, else 0)
  bool softrank_;               // sampling = "softrank" (ranked by value, not by strata)
  double softrank_beta_;        // softrank_beta
  std::uint64_t seed_;          // selection.seed, for softrank's keys
  std::uint64_t gap_;           // min_gap_frames, 0 for the baselines
  bool whole_block_;            // softrank, or a detector weight: the pool is the block
  std::size_t pool_;            // candidates held: see PoolSize
  std::size_t block_pool_ = 0;  // this block's: pool_, or fewer under a budget (BeginBlock)
  std::size_t in_block_ = 0;
  std::chrono::nanoseconds last_time_{0};
  std::chrono::nanoseconds block_start_{0}, last_span_{0};  // stream time
  std::vector<Held> heap_;
  std::vector<char> chosen_;  // per heap_ entry at the block's end; capacity pool_
  // logdet only, all fixed at creation: pool_ x dim_ features (by Held::row),
  // pool_ x k_ Cholesky factors, and per heap_ entry at the block's end.
  std::vector<double> features_, factors_, residual_, quality_, scratch_;
  std::vector<char> blocked_;  // within gap_ of a pick
  // strata only: each stratum's best so far, pool_ of them; this block
  // uses the first block_pool_.
  std::vector<std::optional<Candidate>> stratum_best_;
  // settling_ only: each of the k strata's best unsettled frame so far.
  std::vector<std::optional<Candidate>> unsettled_best_;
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
    // An unsettled value is on another scale: neither selected nor a part
    // of the quantile that later values are held to.
    if (!c.eligible || !c.settled) {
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

Result<std::unique_ptr<Selector>> MakeSelector(const config::SelectionConfig& c,
                                               std::size_t kernel_dim) {
  if (!(c.rate > 0 && c.rate <= 1)) return InvalidArgument("selection.rate: must be in (0, 1]");
  using config::Policy;
  if (c.policy == Policy::kBlockTopk && c.diversity == config::Diversity::kLogdet &&
      kernel_dim == 0)
    return InvalidArgument(
        "selection.diversity = \"logdet\": the selector was given no kernel features");
  using Rank = BlockTopK::Rank;
  switch (c.policy) {
    case Policy::kBlockTopk:
      return std::unique_ptr<Selector>(new BlockTopK(c, Rank::kValue, kernel_dim));
    case Policy::kDensity:
      return std::unique_ptr<Selector>(new BlockTopK(c, Rank::kObjects, kernel_dim));
    case Policy::kBlockRandom:
      return std::unique_ptr<Selector>(new BlockTopK(c, Rank::kRandom, kernel_dim));
    case Policy::kEvent:
      return std::unique_ptr<Selector>(new BlockTopK(c, Rank::kObjectChanges, kernel_dim));
    case Policy::kThreshold:
      return std::unique_ptr<Selector>(new Threshold(c));
    case Policy::kRandom:
      return std::unique_ptr<Selector>(new RandomPolicy(c));
    case Policy::kPeriodic:
      return std::unique_ptr<Selector>(new Periodic(c));
  }
  return InvalidArgument("selection.policy: not one of " + config::ChoiceList<Policy>());
}

}  // namespace framescope::valuation
