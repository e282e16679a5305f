// Dataset-level occupancy confusion and IoU (docs/data-eval.md §5.2).
#include "eval/occ_metrics.h"

#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/strings.h"

namespace sw {

OccConfusion::OccConfusion(int64_t num_classes) : n_(num_classes) {
  SW_CHECK(num_classes >= 2, "OccConfusion: needs at least 2 labels (one semantic + free), got ", num_classes);
  hist_.assign(static_cast<size_t>(n_ * n_), 0);
}

void OccConfusion::add(const torch::Tensor& gt, const torch::Tensor& pred, const torch::Tensor& mask,
                       const std::string& what) {
  SW_CHECK_DATA(gt.sizes() == pred.sizes(), what, ": ground truth has shape ", gt.sizes(), " but prediction has ",
                pred.sizes());
  SW_CHECK_DATA(!gt.is_floating_point() && !pred.is_floating_point(), what,
                ": labels must be integers, got dtypes ", gt.dtype(), " and ", pred.dtype());
  torch::NoGradGuard no_grad;
  torch::Tensor g = gt.reshape({-1}).to(torch::kLong);
  torch::Tensor p = pred.reshape({-1}).to(torch::kLong);
  if (mask.defined()) {
    SW_CHECK_DATA(mask.sizes() == gt.sizes(), what, ": mask has shape ", mask.sizes(), " but labels have ",
                  gt.sizes());
    const torch::Tensor sel = mask.reshape({-1}).ne(0).to(g.device());
    g = g.index({sel});
    p = p.index({sel.to(p.device())});
  }
  if (g.numel() > 0) {
    const int64_t gmin = g.min().item<int64_t>(), gmax = g.max().item<int64_t>();
    const int64_t pmin = p.min().item<int64_t>(), pmax = p.max().item<int64_t>();
    SW_CHECK_DATA(gmin >= 0 && gmax < n_, what, ": ground-truth labels must be in [0, ", n_ - 1, "], found ",
                  gmin, " .. ", gmax);
    SW_CHECK_DATA(pmin >= 0 && pmax < n_, what, ": predicted labels must be in [0, ", n_ - 1, "], found ", pmin,
                  " .. ", pmax);
    const torch::Tensor counts =
        torch::bincount(g * n_ + p.to(g.device()), /*weights=*/{}, /*minlength=*/n_ * n_).to(torch::kCPU).contiguous();
    const int64_t* c = counts.data_ptr<int64_t>();
    for (size_t i = 0; i < hist_.size(); ++i) hist_[i] += c[i];
  }
  ++samples_;
}

void OccConfusion::merge(const OccConfusion& other) {
  SW_CHECK(other.n_ == n_, "OccConfusion::merge: ", other.n_, " labels vs ", n_);
  for (size_t i = 0; i < hist_.size(); ++i) hist_[i] += other.hist_[i];
  samples_ += other.samples_;
}

std::vector<double> OccConfusion::per_class_iou() const {
  std::vector<double> iou(static_cast<size_t>(n_));
  for (int64_t c = 0; c < n_; ++c) {
    int64_t row = 0, col = 0;
    for (int64_t k = 0; k < n_; ++k) {
      row += at(c, k);
      col += at(k, c);
    }
    const int64_t tp = at(c, c);
    const int64_t uni = row + col - tp;
    iou[static_cast<size_t>(c)] =
        uni == 0 ? std::numeric_limits<double>::quiet_NaN() : static_cast<double>(tp) / static_cast<double>(uni);
  }
  return iou;
}

double OccConfusion::miou() const {
  const auto iou = per_class_iou();
  double sum = 0;
  int64_t n = 0;
  for (int64_t c = 0; c < n_ - 1; ++c)
    if (!std::isnan(iou[static_cast<size_t>(c)])) {
      sum += iou[static_cast<size_t>(c)];
      ++n;
    }
  return n == 0 ? std::numeric_limits<double>::quiet_NaN() : sum / static_cast<double>(n);
}

double OccConfusion::geometric_iou() const {
  const int64_t free = n_ - 1;
  int64_t tp = 0, fp = 0, fn = 0;
  for (int64_t g = 0; g < n_; ++g)
    for (int64_t p = 0; p < n_; ++p) {
      const bool go = g != free, po = p != free;
      if (go && po) tp += at(g, p);
      else if (!go && po) fp += at(g, p);
      else if (go && !po) fn += at(g, p);
    }
  const int64_t den = tp + fp + fn;
  return den == 0 ? std::numeric_limits<double>::quiet_NaN() : static_cast<double>(tp) / static_cast<double>(den);
}

std::vector<int64_t> OccConfusion::gt_counts() const {
  std::vector<int64_t> rows(static_cast<size_t>(n_), 0);
  for (int64_t g = 0; g < n_; ++g)
    for (int64_t p = 0; p < n_; ++p) rows[static_cast<size_t>(g)] += at(g, p);
  return rows;
}

int64_t OccConfusion::most_frequent_gt_class() const {
  const auto rows = gt_counts();
  int64_t mode = 0;
  for (int64_t c = 1; c < n_ - 1; ++c)
    if (rows[static_cast<size_t>(c)] > rows[static_cast<size_t>(mode)]) mode = c;
  return mode;
}

OccConfusion OccConfusion::constant_prediction(int64_t label) const {
  SW_CHECK(label >= 0 && label < n_, "OccConfusion::constant_prediction: label ", label, " is not in [0, ", n_ - 1,
           "]");
  OccConfusion out(n_);
  const auto rows = gt_counts();
  for (int64_t g = 0; g < n_; ++g) out.hist_[static_cast<size_t>(g * n_ + label)] = rows[static_cast<size_t>(g)];
  out.samples_ = samples_;
  return out;
}

ForecastOccEvaluator::ForecastOccEvaluator(std::vector<int64_t> offsets, int64_t num_classes)
    : offsets_(std::move(offsets)) {
  SW_CHECK(!offsets_.empty(), "ForecastOccEvaluator: no horizons");
  for (size_t i = 0; i < offsets_.size(); ++i) {
    SW_CHECK(offsets_[i] >= 0, "ForecastOccEvaluator: negative key-frame offset ", offsets_[i]);
    for (size_t j = 0; j < i; ++j)
      SW_CHECK(offsets_[j] != offsets_[i], "ForecastOccEvaluator: offset ", offsets_[i], " listed twice");
    acc_.emplace_back(num_classes);
  }
}

size_t ForecastOccEvaluator::index_of(int64_t offset) const {
  for (size_t i = 0; i < offsets_.size(); ++i)
    if (offsets_[i] == offset) return i;
  std::vector<std::string> known;
  for (auto o : offsets_) known.push_back(std::to_string(o));
  SW_THROW(Error, "key-frame offset ", offset, " is not evaluated (evaluated: ", join(known, ", "), ")");
}

void ForecastOccEvaluator::add(int64_t offset, const torch::Tensor& gt, const torch::Tensor& pred,
                               const torch::Tensor& mask, const std::string& what) {
  acc_[index_of(offset)].add(gt, pred, mask, what);
}

namespace {
template <class F>
double mean_over_future(const std::vector<int64_t>& offsets, const std::vector<OccConfusion>& acc, F metric) {
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < offsets.size(); ++i)
    if (offsets[i] > 0) {
      sum += metric(acc[i]);
      ++n;
    }
  return n == 0 ? std::numeric_limits<double>::quiet_NaN() : sum / n;
}
}  // namespace

double ForecastOccEvaluator::average_miou() const {
  return mean_over_future(offsets_, acc_, [](const OccConfusion& c) { return c.miou(); });
}

double ForecastOccEvaluator::average_iou() const {
  return mean_over_future(offsets_, acc_, [](const OccConfusion& c) { return c.geometric_iou(); });
}

std::string horizon_key(int64_t offset) {
  // 0.5 s per key frame: 2 -> "1s", 3 -> "1.5s"
  return std::to_string(offset / 2) + (offset % 2 ? ".5" : "") + "s";
}

std::string horizon_label(int64_t offset) {
  std::string key = horizon_key(offset);
  return key.insert(key.size() - 1, " ");  // "1 s"
}

}  // namespace sw
