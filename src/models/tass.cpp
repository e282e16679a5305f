// Temporal-Aware Self-Scheduling (docs/model.md §7) and the training phase of an epoch (§7.4, §8.4).
#include "models/tass.h"

#include <algorithm>
#include <cstdio>
#include <charconv>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>

#include "core/error.h"
#include "core/strings.h"

namespace sw {

bool is_static_class(int64_t label) { return label == 0 || label == 1 || (label >= 11 && label <= 16); }

torch::Tensor static_class_mask(const torch::Tensor& labels) {
  return labels.le(1).logical_and(labels.ge(0)).logical_or(labels.ge(11).logical_and(labels.le(16)));
}

torch::Tensor tass_initial_counts(int64_t num_queries, int64_t num_stamps, torch::Device device) {
  SW_CHECK(num_queries >= 1 && num_stamps >= 1, "tass: need at least one query and one stamp, got ", num_queries, " x ",
           num_stamps);
  return torch::ones({num_queries, num_stamps}, torch::TensorOptions().dtype(torch::kLong).device(device));
}

void tass_accumulate(torch::Tensor& counts, const torch::Tensor& matched_labels, const torch::Tensor& matched_stamps) {
  torch::NoGradGuard no_grad;
  SW_CHECK(counts.defined() && counts.dim() == 2 && counts.scalar_type() == torch::kLong,
           "tass_accumulate: counts must be (N, T) int64");
  const int64_t n = counts.size(0), t = counts.size(1);
  SW_CHECK(matched_labels.dim() == 2 && matched_labels.size(0) == n, "tass_accumulate: matched_labels must be (", n,
           ", R), got ", matched_labels.sizes());
  const int64_t r = matched_labels.size(1);
  SW_CHECK(matched_stamps.dim() == 3 && matched_stamps.size(0) == n && matched_stamps.size(1) == r &&
               matched_stamps.size(2) == t,
           "tass_accumulate: matched_stamps must be (", n, ", ", r, ", ", t, "), got ", matched_stamps.sizes());
  const torch::Tensor keep = static_class_mask(matched_labels.to(counts.device(), torch::kLong)).unsqueeze(-1);
  const torch::Tensor stamps = matched_stamps.to(counts.device(), torch::kLong).ne(0).logical_and(keep);
  counts.add_(stamps.to(torch::kLong).sum(1));
}

void tass_accumulate_matches(torch::Tensor& counts, const torch::Tensor& pred_to_gt, const torch::Tensor& gt_labels,
                             const torch::Tensor& gt_stamps) {
  SW_CHECK(counts.defined() && counts.dim() == 2, "tass_accumulate_matches: counts must be (N, T)");
  const int64_t n = counts.size(0), t = counts.size(1);
  SW_CHECK(pred_to_gt.dim() == 1 && pred_to_gt.size(0) % n == 0 && pred_to_gt.size(0) > 0,
           "tass_accumulate_matches: pred_to_gt must hold R points for each of the ", n, " queries, got ",
           pred_to_gt.sizes());
  SW_CHECK(gt_labels.dim() == 1 && gt_stamps.dim() == 2 && gt_stamps.size(0) == gt_labels.size(0) &&
               gt_stamps.size(1) == t,
           "tass_accumulate_matches: gt_labels (Ng,) and gt_stamps (Ng, ", t, ") expected, got ", gt_labels.sizes(),
           " and ", gt_stamps.sizes());
  const int64_t r = pred_to_gt.size(0) / n;
  const torch::Tensor idx = pred_to_gt.to(gt_labels.device(), torch::kLong);
  tass_accumulate(counts, gt_labels.index_select(0, idx).reshape({n, r}),
                  gt_stamps.index_select(0, idx).reshape({n, r, t}));
}

std::vector<int64_t> assign_max_proportion(const std::vector<std::vector<int64_t>>& counts,
                                           const std::vector<int64_t>& capacities) {
  const int64_t n = static_cast<int64_t>(counts.size());
  const int64_t t = static_cast<int64_t>(capacities.size());
  if (n == 0) SW_THROW(DataError, "tass assign: the counts matrix has no rows");
  if (t == 0) SW_THROW(ConfigError, "tass assign: no capacities given");
  int64_t cap_sum = 0;
  for (size_t k = 0; k < capacities.size(); ++k) {
    if (capacities[k] < 0) SW_THROW(ConfigError, "tass assign: capacity ", k, " is negative (", capacities[k], ")");
    cap_sum += capacities[k];
  }
  if (cap_sum != n)
    SW_THROW(ConfigError, "tass assign: the capacities sum to ", cap_sum, " but there are ", n, " queries (rows)");

  // Row-normalised proportions in float32 (the reference divides int64 tensors -> float32).
  std::vector<float> f(static_cast<size_t>(n * t));
  for (int64_t q = 0; q < n; ++q) {
    const auto& row = counts[q];
    if (static_cast<int64_t>(row.size()) != t)
      SW_THROW(DataError, "tass assign: query ", q, " has ", row.size(), " counts but there are ", t, " capacities");
    int64_t sum = 0;
    for (int64_t k = 0; k < t; ++k) {
      if (row[k] < 0) SW_THROW(DataError, "tass assign: query ", q, " column ", k, " has a negative count ", row[k]);
      sum += row[k];
    }
    if (sum <= 0) SW_THROW(DataError, "tass assign: query ", q, " has a zero total count (proportions undefined)");
    for (int64_t k = 0; k < t; ++k) f[q * t + k] = static_cast<float>(row[k]) / static_cast<float>(sum);
  }

  std::vector<char> full(t, 0);
  std::vector<int64_t> count(t, 0);
  for (int64_t k = 0; k < t; ++k) full[k] = capacities[k] == 0;
  // A full column counts as -1, below every proportion (the reference writes 0; see the header).
  auto value = [&](int64_t q, int64_t k) { return full[k] ? -1.0f : f[q * t + k]; };
  auto first_argmax = [&](int64_t q) {
    int64_t best = 0;
    for (int64_t k = 1; k < t; ++k)
      if (value(q, k) > value(q, best)) best = k;
    return best;
  };
  std::vector<float> key(n);
  auto refresh_keys = [&](const std::vector<int64_t>& order, int64_t from) {
    for (int64_t i = from; i < n; ++i) key[order[i]] = value(order[i], first_argmax(order[i]));
  };
  auto sort_from = [&](std::vector<int64_t>& order, int64_t from) {
    std::sort(order.begin() + from, order.end(), [&](int64_t a, int64_t b) {
      if (key[a] != key[b]) return key[a] > key[b];
      return a < b;
    });
  };

  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  refresh_keys(order, 0);
  sort_from(order, 0);
  std::vector<int64_t> stamp(n, -1);
  for (int64_t i = 0; i < n; ++i) {
    const int64_t q = order[i];
    const int64_t ts = first_argmax(q);
    stamp[q] = ts;
    if (++count[ts] == capacities[ts]) {  // bucket ts is full: drop its column for the waiting queries
      full[ts] = 1;
      refresh_keys(order, i + 1);
      sort_from(order, i + 1);
    }
  }
  return stamp;
}

std::vector<int64_t> assign_max_proportion(const torch::Tensor& counts, const std::vector<int64_t>& capacities) {
  SW_CHECK(counts.defined() && counts.dim() == 2, "tass assign: counts must be (N, T), got ",
           counts.defined() ? counts.sizes() : at::IntArrayRef{});
  SW_CHECK(!counts.is_floating_point(), "tass assign: counts must be integers, got ", counts.scalar_type());
  const torch::Tensor c = counts.detach().to(torch::kCPU, torch::kLong).contiguous();
  const int64_t n = c.size(0), t = c.size(1);
  const int64_t* p = c.data_ptr<int64_t>();
  std::vector<std::vector<int64_t>> rows(n);
  for (int64_t q = 0; q < n; ++q) rows[q].assign(p + q * t, p + (q + 1) * t);
  return assign_max_proportion(rows, capacities);
}

std::vector<int64_t> assign_manual(const std::vector<int64_t>& capacities) {
  std::vector<int64_t> stamp;
  for (size_t k = 0; k < capacities.size(); ++k) {
    if (capacities[k] < 0) SW_THROW(ConfigError, "tass assign: capacity ", k, " is negative (", capacities[k], ")");
    stamp.insert(stamp.end(), static_cast<size_t>(capacities[k]), static_cast<int64_t>(k));
  }
  return stamp;
}

std::vector<int64_t> assign_none(int64_t num_queries) {
  SW_CHECK(num_queries >= 0, "tass assign: negative query count ", num_queries);
  return std::vector<int64_t>(static_cast<size_t>(num_queries), 0);
}

torch::Tensor stamps_tensor(const std::vector<int64_t>& stamps, torch::Device device) {
  return torch::tensor(stamps, torch::kLong).to(device);
}

namespace {

std::string trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return std::string(s.substr(b, e - b));
}

// A non-negative decimal integer, or false.
bool parse_count(const std::string& text, int64_t& out) {
  if (text.empty()) return false;
  for (char ch : text)
    if (ch < '0' || ch > '9') return false;
  const auto res = std::from_chars(text.data(), text.data() + text.size(), out);
  return res.ec == std::errc() && res.ptr == text.data() + text.size();
}

}  // namespace

std::vector<std::vector<int64_t>> read_counts_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) SW_THROW(DataError, "cannot open counts file '", path, "'");
  std::vector<std::vector<int64_t>> rows;
  std::string line;
  int64_t line_no = 0, first_line = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    std::vector<int64_t> row;
    const std::vector<std::string> fields = split(line, ',');
    for (size_t k = 0; k < fields.size(); ++k) {
      const std::string v = trim(fields[k]);
      int64_t x = 0;
      if (!parse_count(v, x))
        SW_THROW(DataError, path, ":", line_no, ": value ", k + 1, " '", v,
                 "' is not a non-negative integer (expected comma-separated counts)");
      row.push_back(x);
    }
    if (!rows.empty() && row.size() != rows.front().size())
      SW_THROW(DataError, path, ":", line_no, ": ", row.size(), " values, but line ", first_line, " has ",
               rows.front().size());
    int64_t sum = 0;
    for (int64_t x : row) {
      if (sum > std::numeric_limits<int64_t>::max() - x)
        SW_THROW(DataError, path, ":", line_no, ": the counts overflow a 64-bit sum");
      sum += x;
    }
    if (sum == 0)
      SW_THROW(DataError, path, ":", line_no, ": the counts sum to zero (every query needs a positive total)");
    if (rows.empty()) first_line = line_no;
    rows.push_back(std::move(row));
  }
  if (rows.empty()) SW_THROW(DataError, "counts file '", path, "' has no rows");
  return rows;
}

std::vector<int64_t> parse_capacities(const std::string& text) {
  std::vector<int64_t> caps;
  const std::vector<std::string> fields = split(text, ',');
  for (size_t k = 0; k < fields.size(); ++k) {
    const std::string v = trim(fields[k]);
    int64_t x = 0;
    if (!parse_count(v, x))
      SW_THROW(ConfigError, "--capacities: element ", k + 1, " '", v, "' is not a non-negative integer (in '", text, "')");
    caps.push_back(x);
  }
  if (caps.empty()) SW_THROW(ConfigError, "--capacities: no values given");
  return caps;
}

std::string tass_summary(const torch::Tensor& counts, const std::vector<int64_t>& capacities, SchedulingMode mode,
                         int64_t first_rows, const std::vector<int64_t>& in_use) {
  SW_CHECK(counts.defined() && counts.dim() == 2 && !counts.is_floating_point(),
           "tass show: the statistics must be an (N, T) integer matrix, got ",
           counts.defined() ? counts.sizes() : at::IntArrayRef{});
  const torch::Tensor c = counts.detach().to(torch::kCPU, torch::kLong).contiguous();
  const int64_t n = c.size(0), t = c.size(1);
  SW_CHECK(static_cast<int64_t>(capacities.size()) == t, "tass show: ", capacities.size(), " capacities for ", t,
           " stamp columns");
  const int64_t* m = c.data_ptr<int64_t>();
  std::vector<int64_t> argmax(n, 0), col_total(t, 0), col_excess(t, 0), hist(t, 0);
  int64_t total = 0;
  for (int64_t q = 0; q < n; ++q) {
    for (int64_t k = 0; k < t; ++k) {
      const int64_t v = m[q * t + k];
      col_total[k] += v;
      col_excess[k] += v - 1;
      total += v;
      if (v > m[q * t + argmax[q]]) argmax[q] = k;
    }
    ++hist[argmax[q]];
  }
  std::vector<int64_t> stamps;
  if (mode == SchedulingMode::kNone) stamps = assign_none(n);
  else if (mode == SchedulingMode::kManual) stamps = assign_manual(capacities);
  else stamps = assign_max_proportion(c, capacities);
  SW_CHECK(static_cast<int64_t>(stamps.size()) == n, "tass show: the capacities give ", stamps.size(),
           " stamps for ", n, " queries");
  std::vector<int64_t> got(t, 0), own(t, 0);
  for (int64_t q = 0; q < n; ++q) {
    ++got[stamps[q]];
    if (stamps[q] == argmax[q]) ++own[stamps[q]];
  }

  std::ostringstream os;
  os << "statistics matrix M: " << n << " queries x " << t << " stamps, total " << total << " (" << total - n * t
     << " accumulated over the initial ones)\n";
  os << "stamp  capacity  column_total  accumulated  argmax_queries  assigned  assigned_own_argmax\n";
  for (int64_t k = 0; k < t; ++k) {
    char line[160];
    std::snprintf(line, sizeof(line), "%5lld  %8lld  %12lld  %11lld  %14lld  %8lld  %19lld\n", static_cast<long long>(k),
                  static_cast<long long>(capacities[k]), static_cast<long long>(col_total[k]),
                  static_cast<long long>(col_excess[k]), static_cast<long long>(hist[k]), static_cast<long long>(got[k]),
                  static_cast<long long>(own[k]));
    os << line;
  }
  os << "assignment (" << choice_name(mode) << "): stamp counts [";
  for (int64_t k = 0; k < t; ++k) os << (k ? ", " : "") << got[k];
  os << "]\n";
  if (!in_use.empty()) {
    SW_CHECK(static_cast<int64_t>(in_use.size()) == n, "tass show: ", in_use.size(), " stored stamps for ", n, " queries");
    int64_t differ = 0;
    for (int64_t q = 0; q < n; ++q) differ += in_use[q] != stamps[q];
    os << "stamps stored with the matrix: " << differ << " of " << n << " queries differ from the recomputed assignment\n";
  }
  const int64_t rows = std::min<int64_t>(std::max<int64_t>(first_rows, 0), n);
  if (rows > 0) {
    os << "first " << rows << " rows: query: counts -> argmax, stamp" << (in_use.empty() ? "" : " (stored)") << "\n";
    for (int64_t q = 0; q < rows; ++q) {
      os << "  " << q << ": [";
      for (int64_t k = 0; k < t; ++k) os << (k ? ", " : "") << m[q * t + k];
      os << "] -> " << argmax[q] << ", " << stamps[q];
      if (!in_use.empty()) os << " (" << in_use[q] << ")";
      os << "\n";
    }
  }
  return os.str();
}

TrainPhase train_phase(int64_t epoch, int64_t finetune_epoch, int64_t epochs, int64_t num_future, bool extra_plan_step,
                       int64_t num_layers) {
  SW_CHECK(epochs >= 1 && epoch >= 0 && epoch < epochs, "train_phase: epoch ", epoch, " outside [0, ", epochs, ")");
  SW_CHECK(num_future >= 1, "train_phase: need at least one future frame, got ", num_future);
  SW_CHECK(finetune_epoch >= 0, "train_phase: negative finetune_epoch ", finetune_epoch);
  TrainPhase p;
  p.epoch = epoch;
  p.pretrain = epoch < finetune_epoch;
  p.forecast_steps = std::max<int64_t>(1, std::min<int64_t>(epoch - finetune_epoch + 1, num_future));
  p.traj_steps = p.pretrain ? 1 : (extra_plan_step ? std::min<int64_t>(p.forecast_steps + 1, num_future) : p.forecast_steps);
  p.reset_stats = p.pretrain;
  p.assign_every_iteration = p.pretrain;
  p.assign_at_epoch_start = !p.pretrain;
  p.install_temporal_mask = !p.pretrain;
  p.forecast_loss_weight = p.pretrain ? 0.0 : 1.0;
  p.stats_decoder_layers = p.pretrain ? num_layers : 1;
  return p;
}

TemporalScheduler::TemporalScheduler(SchedulingMode mode, std::vector<int64_t> capacities, TassReduce distributed,
                                     AllReduceFn all_reduce, torch::Device device)
    : mode_(mode), capacities_(std::move(capacities)), distributed_(distributed), all_reduce_(std::move(all_reduce)) {
  int64_t n = 0;
  for (int64_t c : capacities_) {
    if (c < 0) SW_THROW(ConfigError, "tass: negative capacity ", c);
    n += c;
  }
  if (n < 1 || capacities_.empty()) SW_THROW(ConfigError, "tass: the capacities must sum to at least one query");
  counts_ = tass_initial_counts(n, static_cast<int64_t>(capacities_.size()), device);
}

void TemporalScheduler::set_counts(torch::Tensor counts) {
  SW_CHECK(counts.defined() && counts.dim() == 2 && counts.scalar_type() == torch::kLong &&
               counts.size(0) == counts_.size(0) && counts.size(1) == counts_.size(1),
           "tass: statistics must be (", counts_.size(0), ", ", counts_.size(1), ") int64, got ",
           counts.defined() ? counts.sizes() : at::IntArrayRef{}, " ", counts.defined() ? counts.scalar_type() : torch::kLong);
  counts_ = std::move(counts);
}

void TemporalScheduler::reset() {
  torch::NoGradGuard no_grad;
  counts_.fill_(1);
}

torch::Tensor TemporalScheduler::assignment_counts() const {
  if (distributed_ == TassReduce::kAllreduce && all_reduce_) {
    torch::Tensor excess = counts_.clone().sub_(1);
    all_reduce_(excess);
    return excess.add_(1);
  }
  return counts_;
}

std::vector<int64_t> TemporalScheduler::assign() const {
  if (mode_ == SchedulingMode::kNone) return assign_none(num_queries());
  if (mode_ == SchedulingMode::kManual) return assign_manual(capacities_);
  return assign_max_proportion(assignment_counts(), capacities_);
}

}  // namespace sw
