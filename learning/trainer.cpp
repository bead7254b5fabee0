#include "framescope/learning/trainer.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>

#include "focal_loss.h"
#include "framescope/base/durable_file.h"
#include "json_file.h"

namespace framescope::learning {
namespace {

constexpr float kBeta1 = 0.9f, kBeta2 = 0.999f, kAdamEps = 1e-8f;

nlohmann::json Flat(const Eigen::MatrixXf& m) {
  return std::vector<float>(m.data(), m.data() + m.size());
}

Status Unflat(const nlohmann::json& j, const std::string& where, const char* name,
              Eigen::Index rows, Eigen::Index cols, Eigen::MatrixXf& out) {
  const auto it = j.find(name);
  if (it == j.end() || !it->is_array() || it->size() != static_cast<std::size_t>(rows * cols))
    return Corrupt(where + ": '" + name + "' is missing or has the wrong size");
  out.resize(rows, cols);
  for (Eigen::Index i = 0; i < rows * cols; ++i) {
    const auto& x = (*it)[static_cast<std::size_t>(i)];
    if (!x.is_number()) return Corrupt(where + ": '" + name + "' holds a non-number");
    out.data()[i] = x.get<float>();
  }
  return Status::Ok();
}

}  // namespace

HeadTrainer::HeadTrainer(DetectionHead head, TrainOptions options)
    : head_(std::move(head)), options_(options), rng_(options.seed) {
  head_.Fold();  // Accumulate runs the head's folded forward pass
  m_w_ = Eigen::MatrixXf::Zero(head_.weights().rows(), head_.weights().cols());
  v_w_ = m_w_;
  m_b_ = Eigen::VectorXf::Zero(head_.bias().size());
  v_b_ = m_b_;
}

double HeadTrainer::Accumulate(const Example& e, Eigen::MatrixXf* grad_w, Eigen::VectorXf* grad_b,
                               std::mt19937_64* sample) const {
  const int k_count = head_.classes();
  const Targets& t = *e.targets;
  // Which cells this frame's pass reads: all of them, or (trainer.h) every
  // object cell, in grid order, then a uniform sample of the background,
  // each sampled cell standing for background_weight cells.
  bool sampled = false;
  std::size_t object_cells = 0;
  float background_weight = 1;
  if (sample != nullptr && options_.negative_cells > 0) {
    cells_.clear();
    background_.clear();
    for (Eigen::Index cell = 0; cell < t.heat.cols(); ++cell)
      (t.heat.col(cell).maxCoeff() > 0 ? cells_ : background_).push_back(static_cast<int>(cell));
    const auto m = static_cast<std::size_t>(options_.negative_cells);
    if (background_.size() > m) {
      sampled = true;
      object_cells = cells_.size();
      for (std::size_t i = 0; i < m; ++i) {  // partial Fisher-Yates
        std::uniform_int_distribution<std::size_t> pick(i, background_.size() - 1);
        std::swap(background_[i], background_[pick(*sample)]);
        cells_.push_back(background_[i]);
      }
      background_weight = static_cast<float>(background_.size()) / static_cast<float>(m);
    }
  }
  // The head's own forward pass (Step keeps its folded weights current).
  if (sampled)
    head_.ForwardAt(e.map, cells_, scratch_);
  else
    head_.Forward(e.map, scratch_);
  const Eigen::MatrixXf& logits = scratch_.logits;
  const bool want_grad = grad_w != nullptr;
  if (want_grad) grad_z_.setZero(logits.rows(), logits.cols());
  double loss = 0;
  // Focal loss on every cell read (focal_loss.h).
  for (Eigen::Index j = 0; j < logits.cols(); ++j) {
    const Eigen::Index cell = sampled ? cells_[static_cast<std::size_t>(j)] : j;
    const float weight =
        sampled && static_cast<std::size_t>(j) >= object_cells ? background_weight : 1.0f;
    for (int k = 0; k < k_count; ++k) {
      const auto [l, g] = FocalHeat(logits(k, j), t.heat(k, cell));
      loss += static_cast<double>(weight * l);
      if (want_grad) grad_z_(k, j) = weight * g;
    }
  }
  // Edge distances are all sizes; log-size-offset has two of each.
  const bool edges = head_.box_encoding() == BoxEncoding::kEdgeDistances;
  const float second = edges ? options_.size_weight : options_.offset_weight;
  const float weight[4] = {options_.size_weight, options_.size_weight, second, second};
  for (const RegressionTarget& r : t.regression) {
    // A regression cell is a centre (heat 1), so a sampled pass read it
    // among the object cells, which are in grid order.
    Eigen::Index j = r.cell;
    if (sampled) {
      const auto end = cells_.begin() + static_cast<std::ptrdiff_t>(object_cells);
      j = std::lower_bound(cells_.begin(), end, r.cell) - cells_.begin();
    }
    for (int i = 0; i < DetectionHead::kRegressions; ++i) {
      const float d = logits(k_count + i, j) - r.value[i];
      loss += static_cast<double>(weight[i] * std::abs(d));
      if (want_grad) grad_z_(k_count + i, j) += weight[i] * static_cast<float>((d > 0) - (d < 0));
    }
  }
  if (want_grad) {
    // dL/dW = dZ ((F - 1 m^T) diag(s)) = (dZ F - (dZ 1) m^T) diag(s): the
    // standardised features are never formed. F is what the forward pass
    // read (it stays in scratch_ until the next one).
    const Eigen::Map<const Eigen::MatrixXf> f =
        sampled ? Eigen::Map<const Eigen::MatrixXf>(
                      scratch_.gathered.data(), scratch_.gathered.rows(), scratch_.gathered.cols())
        : head_.lifted()
            ? Eigen::Map<const Eigen::MatrixXf>(scratch_.lifted.data(), scratch_.lifted.rows(),
                                                scratch_.lifted.cols())
            : Eigen::Map<const Eigen::MatrixXf>(
                  e.map.data, static_cast<Eigen::Index>(e.map.cells()), e.map.channels);
    const Eigen::VectorXf row_sums = grad_z_.rowwise().sum();
    grad_w->noalias() +=
        (grad_z_ * f - row_sums * head_.mean().transpose()) * head_.inv_std().asDiagonal();
    *grad_b += row_sums;
  }
  return loss;
}

double HeadTrainer::Loss(std::span<const Example> examples) const {
  double loss = 0;
  int objects = 0;
  for (const Example& e : examples) {
    loss += Accumulate(e, nullptr, nullptr, nullptr);
    objects += e.targets->positives;
  }
  return loss / std::max(1, objects);
}

double HeadTrainer::GradientOf(std::span<const Example> examples, Eigen::MatrixXf& grad_w,
                               Eigen::VectorXf& grad_b, std::mt19937_64* sample) const {
  grad_w = Eigen::MatrixXf::Zero(head_.weights().rows(), head_.weights().cols());
  grad_b = Eigen::VectorXf::Zero(head_.bias().size());
  double loss = 0;
  int objects = 0;
  for (const Example& e : examples) {
    loss += Accumulate(e, &grad_w, &grad_b, sample);
    objects += e.targets->positives;
  }
  const float norm = 1.0f / static_cast<float>(std::max(1, objects));
  grad_w *= norm;
  grad_b *= norm;
  return loss * static_cast<double>(norm);
}

double HeadTrainer::Gradient(std::span<const Example> examples, Eigen::MatrixXf& grad_w,
                             Eigen::VectorXf& grad_b) const {
  return GradientOf(examples, grad_w, grad_b, nullptr);
}

double HeadTrainer::SampledGradient(std::span<const Example> examples, Eigen::MatrixXf& grad_w,
                                    Eigen::VectorXf& grad_b, std::mt19937_64& rng) const {
  return GradientOf(examples, grad_w, grad_b, &rng);
}

double HeadTrainer::Step(std::span<const Example> examples) {
  if (examples.empty()) return 0;
  std::vector<std::size_t> order(examples.size());
  std::iota(order.begin(), order.end(), 0);
  const std::size_t batch =
      std::min(order.size(), static_cast<std::size_t>(std::max(1, options_.batch)));
  // Partial Fisher-Yates: the first `batch` entries are a uniform sample.
  for (std::size_t i = 0; i < batch; ++i) {
    std::uniform_int_distribution<std::size_t> pick(i, order.size() - 1);
    std::swap(order[i], order[pick(rng_)]);
  }
  std::vector<Example> drawn;
  drawn.reserve(batch);
  for (std::size_t i = 0; i < batch; ++i) drawn.push_back(examples[order[i]]);
  Eigen::MatrixXf grad_w;
  Eigen::VectorXf grad_b;
  const double loss = GradientOf(drawn, grad_w, grad_b, &rng_);
  ++step_;
  const float c1 = 1 - std::pow(kBeta1, static_cast<float>(step_));
  const float c2 = 1 - std::pow(kBeta2, static_cast<float>(step_));
  const float lr = options_.learning_rate;
  m_w_ = kBeta1 * m_w_ + (1 - kBeta1) * grad_w;
  v_w_ = kBeta2 * v_w_ + (1 - kBeta2) * grad_w.cwiseAbs2();
  m_b_ = kBeta1 * m_b_ + (1 - kBeta1) * grad_b;
  v_b_ = kBeta2 * v_b_ + (1 - kBeta2) * grad_b.cwiseAbs2();
  auto& w = head_.weights();
  w *= 1 - lr * options_.weight_decay;
  w.array() -= lr * (m_w_.array() / c1) / ((v_w_.array() / c2).sqrt() + kAdamEps);
  head_.bias().array() -= lr * (m_b_.array() / c1) / ((v_b_.array() / c2).sqrt() + kAdamEps);
  head_.Fold();
  return loss;
}

Status HeadTrainer::SaveCheckpoint(const std::string& path) const {
  nlohmann::json j;
  j["format"] = "framescope-head-checkpoint";
  j["version"] = 1;
  j["step"] = step_;
  j["seed"] = options_.seed;
  std::ostringstream rng;
  rng << rng_;
  j["rng"] = rng.str();
  j["weights"] = Flat(head_.weights());
  j["bias"] = Flat(head_.bias());
  j["m_w"] = Flat(m_w_);
  j["v_w"] = Flat(v_w_);
  j["m_b"] = Flat(m_b_);
  j["v_b"] = Flat(v_b_);
  const std::string text = j.dump() + "\n";
  return WriteFileDurably(path, text);
}

Status HeadTrainer::LoadCheckpoint(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto read, ReadJsonObject(path, "checkpoint"));
  const nlohmann::json& j = read;
  if (j.value("format", "") != "framescope-head-checkpoint")
    return Corrupt(path + ": not a framescope head checkpoint");
  if (!j.contains("step") || !j["step"].is_number_integer() || j["step"].get<int>() < 0)
    return Corrupt(path + ": 'step' must be a non-negative integer");
  if (j.value("seed", std::uint64_t{0}) != options_.seed)
    return InvalidArgument(path + ": made with another seed; resume with the same options");
  const Eigen::Index rows = head_.weights().rows(), cols = head_.weights().cols();
  Eigen::MatrixXf w, b, mw, vw, mb, vb;
  FS_RETURN_IF_ERROR(Unflat(j, path, "weights", rows, cols, w));
  FS_RETURN_IF_ERROR(Unflat(j, path, "bias", rows, 1, b));
  FS_RETURN_IF_ERROR(Unflat(j, path, "m_w", rows, cols, mw));
  FS_RETURN_IF_ERROR(Unflat(j, path, "v_w", rows, cols, vw));
  FS_RETURN_IF_ERROR(Unflat(j, path, "m_b", rows, 1, mb));
  FS_RETURN_IF_ERROR(Unflat(j, path, "v_b", rows, 1, vb));
  std::istringstream rng(j.value("rng", ""));
  std::mt19937_64 restored;
  if (!(rng >> restored)) return Corrupt(path + ": 'rng' is not a generator state");
  head_.weights() = w;
  head_.bias() = b.col(0);
  m_w_ = mw;
  v_w_ = vw;
  m_b_ = mb.col(0);
  v_b_ = vb.col(0);
  rng_ = restored;
  step_ = j["step"].get<int>();
  head_.Fold();
  return Status::Ok();
}

}  // namespace framescope::learning
