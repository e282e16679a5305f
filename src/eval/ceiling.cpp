#include "eval/ceiling.h"

#include <algorithm>
#include <climits>
#include <cstdint>
#include <numeric>
#include <random>

#include "core/error.h"

namespace sw {

const char* ceiling_placement_name(CeilingPlacement p) { return p == CeilingPlacement::kRandom ? "random" : "cover"; }

CeilingPlacement parse_ceiling_placement(const std::string& name) {
  if (name == "random") return CeilingPlacement::kRandom;
  if (name == "cover") return CeilingPlacement::kCover;
  SW_THROW(ConfigError, "placement must be 'random' or 'cover', got '", name, "'");
}

namespace {

/// Orders `v[b, e)` (voxel indices) so that consecutive runs of `r` form compact groups: recursive bisection along
/// the longest axis of the points' bounding box, the split at a multiple of `r` (a balanced k-d tree).
void group_compact(std::vector<int64_t>& v, size_t b, size_t e, size_t r, int64_t Y, int64_t Z) {
  const size_t groups = (e - b + r - 1) / r;
  if (groups <= 1) return;
  auto coord = [&](int64_t x, int a) { return a == 0 ? x / (Y * Z) : a == 1 ? (x / Z) % Y : x % Z; };
  int64_t lo[3] = {INT64_MAX, INT64_MAX, INT64_MAX}, hi[3] = {INT64_MIN, INT64_MIN, INT64_MIN};
  for (size_t n = b; n < e; ++n)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], coord(v[n], a));
      hi[a] = std::max(hi[a], coord(v[n], a));
    }
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;
  const size_t mid = b + (groups / 2) * r;
  std::nth_element(v.begin() + static_cast<std::ptrdiff_t>(b), v.begin() + static_cast<std::ptrdiff_t>(mid),
                   v.begin() + static_cast<std::ptrdiff_t>(e),
                   [&](int64_t x, int64_t y) { return coord(x, axis) < coord(y, axis); });
  group_compact(v, b, mid, r, Y, Z);
  group_compact(v, mid, e, r, Y, Z);
}

/// Adds to `order` (and marks in `chosen`) the voxels of `candidates`, in their order, that have no chosen voxel of
/// the same class within Chebyshev distance `r`.
void add_spread(const std::vector<int64_t>& candidates, const uint8_t* lab, std::vector<int16_t>& chosen,
                int64_t X, int64_t Y, int64_t Z, int64_t r, std::vector<int64_t>& order) {
  for (int64_t v : candidates) {
    if (chosen[v] >= 0) continue;
    const int64_t i = v / (Y * Z), j = (v / Z) % Y, k = v % Z;
    bool near = false;
    for (int64_t a = std::max<int64_t>(0, i - r); a <= std::min(X - 1, i + r) && !near; ++a)
      for (int64_t b = std::max<int64_t>(0, j - r); b <= std::min(Y - 1, j + r) && !near; ++b)
        for (int64_t c = std::max<int64_t>(0, k - r); c <= std::min(Z - 1, k + r); ++c)
          if (chosen[(a * Y + b) * Z + c] == lab[v]) {
            near = true;
            break;
          }
    if (near) continue;
    chosen[v] = lab[v];
    order.push_back(v);
  }
}

}  // namespace

CeilingPoints ceiling_points(const torch::Tensor& gt, int64_t num_queries, int64_t points_per_query,
                             const VoxelizeOptions& opts, CeilingPlacement placement, uint64_t seed) {
  const auto dims = opts.grid_dims();
  SW_CHECK(gt.dim() == 3 && gt.size(0) == dims[0] && gt.size(1) == dims[1] && gt.size(2) == dims[2],
           "ceiling_points: GT grid ", gt.sizes(), ", the voxelisation's grid is (", dims[0], ", ", dims[1], ", ",
           dims[2], ")");
  SW_CHECK(num_queries > 0 && points_per_query > 0, "ceiling_points: ", num_queries, " queries x ", points_per_query,
           " points");
  const int64_t X = dims[0], Y = dims[1], Z = dims[2], C = opts.num_classes();
  const auto g = gt.to(torch::kCPU, torch::kUInt8).contiguous();
  const uint8_t* lab = g.data_ptr<uint8_t>();

  std::vector<int64_t> occupied;
  for (int64_t v = 0; v < X * Y * Z; ++v)
    if (lab[v] < C) occupied.push_back(v);
  std::mt19937_64 rng(seed);
  std::shuffle(occupied.begin(), occupied.end(), rng);

  std::vector<int64_t> order;
  if (placement == CeilingPlacement::kRandom) {
    order = occupied;
  } else {
    std::vector<int16_t> chosen(static_cast<size_t>(X * Y * Z), -1);
    order.reserve(occupied.size());
    add_spread(occupied, lab, chosen, X, Y, Z, 2, order);
    add_spread(occupied, lab, chosen, X, Y, Z, 1, order);
    add_spread(occupied, lab, chosen, X, Y, Z, 0, order);  // the rest
  }
  const int64_t budget = num_queries * points_per_query;
  order.resize(std::min<size_t>(order.size(), static_cast<size_t>(budget)));
  group_compact(order, 0, order.size(), static_cast<size_t>(points_per_query), Y, Z);

  CeilingPoints out;
  out.placed = static_cast<int64_t>(order.size());
  out.occupied = static_cast<int64_t>(occupied.size());
  out.logits = torch::full({num_queries, points_per_query, C}, -20.0f);
  out.points_norm = torch::full({num_queries, points_per_query, 3}, -1.0f);  // outside the range: dropped
  auto L = out.logits.accessor<float, 3>();
  auto P = out.points_norm.accessor<float, 3>();
  const auto& pr = opts.pc_range;
  const double vs = opts.voxel_size;
  for (int64_t n = 0; n < out.placed; ++n) {
    const int64_t q = n / points_per_query, r = n % points_per_query, v = order[static_cast<size_t>(n)];
    const int64_t idx[3] = {v / (Y * Z), (v / Z) % Y, v % Z};
    for (int a = 0; a < 3; ++a) {
      const double centre = pr[a] + (static_cast<double>(idx[a]) + 0.5) * vs;
      P[q][r][a] = static_cast<float>((centre - pr[a]) / (pr[a + 3] - pr[a]));
    }
    L[q][r][lab[v]] = 20.0f;
  }
  // a partly filled last query: its free slots repeat its first point
  const int64_t last = out.placed % points_per_query;
  if (last != 0) {
    const int64_t q = out.placed / points_per_query;
    for (int64_t r = last; r < points_per_query; ++r) {
      out.points_norm[q][r].copy_(out.points_norm[q][0]);
      out.logits[q][r].copy_(out.logits[q][0]);
    }
  }
  return out;
}

}  // namespace sw
