// Planning L2 / collision (docs/data-eval.md §5.4), replicating AD-MLP/deps/stp3/stp3/planning_metrics.py
// `PlanningMetric` (and, with admlp_variant, AD-MLP pytorch/admlp/stp3 `PlanningMetric_3`). Float32 where the
// reference computes in float32 (torch tensors), float64 where it goes through numpy.
#include "eval/plan_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace sw {

namespace {

// skimage/_shared/geometry.pyx point_in_polygon (crossing number; x = col, y = row)
bool point_in_polygon(const std::vector<double>& xp, const std::vector<double>& yp, double x, double y) {
  bool c = false;
  const size_t n = xp.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    if (((yp[i] <= y && y < yp[j]) || (yp[j] <= y && y < yp[i])) &&
        x < (xp[j] - xp[i]) * (y - yp[i]) / (yp[j] - yp[i]) + xp[i])
      c = !c;
  }
  return c;
}

int64_t clip_cell(double v) {
  // numpy astype(int32) truncates toward zero; then np.clip(0, 199)
  if (!(v > -1e9)) return 0;
  if (!(v < 1e9)) return kBevCells - 1;
  return std::clamp<int64_t>(static_cast<int64_t>(v), 0, kBevCells - 1);
}

void check_occ_step(const torch::Tensor& occ) {
  SW_CHECK(occ.device().is_cpu() && occ.is_contiguous() && occ.dim() == 2 && occ.size(0) == kBevCells &&
               occ.size(1) == kBevCells && (occ.scalar_type() == torch::kUInt8 || occ.scalar_type() == torch::kBool),
           "obstacle map must be a contiguous CPU (200, 200) uint8/bool tensor, got ", occ.sizes(), " ",
           occ.dtype(), " on ", occ.device());
}

inline bool occupied(const torch::Tensor& occ, int64_t r, int64_t c) {
  return reinterpret_cast<const uint8_t*>(occ.data_ptr())[r * kBevCells + c] != 0;
}

// Bresenham line (8-connected), setting pixels inside the grid.
void draw_line(uint8_t* g, int64_t r0, int64_t c0, int64_t r1, int64_t c1) {
  const int64_t dr = std::abs(r1 - r0), dc = std::abs(c1 - c0);
  const int64_t sr = r0 < r1 ? 1 : -1, sc = c0 < c1 ? 1 : -1;
  int64_t err = dc - dr;
  for (;;) {
    if (r0 >= 0 && r0 < kBevCells && c0 >= 0 && c0 < kBevCells) g[r0 * kBevCells + c0] = 1;
    if (r0 == r1 && c0 == c1) break;
    const int64_t e2 = 2 * err;
    if (e2 > -dr) {
      err -= dr;
      c0 += sc;
    }
    if (e2 < dc) {
      err += dc;
      r0 += sr;
    }
  }
}

// closed-polygon test for integer vertices: inside (crossing number) or on an edge
bool inside_or_on(const std::vector<double>& xs, const std::vector<double>& ys, double x, double y) {
  const size_t n = xs.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const double cross = (xs[i] - xs[j]) * (y - ys[j]) - (ys[i] - ys[j]) * (x - xs[j]);
    if (std::abs(cross) < 1e-9 && x >= std::min(xs[i], xs[j]) - 1e-9 && x <= std::max(xs[i], xs[j]) + 1e-9 &&
        y >= std::min(ys[i], ys[j]) - 1e-9 && y <= std::max(ys[i], ys[j]) + 1e-9)
      return true;
  }
  return point_in_polygon(xs, ys, x, y);
}

}  // namespace

std::vector<Pixel> polygon_pixels(const std::vector<double>& rows, const std::vector<double>& cols) {
  SW_CHECK(rows.size() == cols.size() && rows.size() >= 3, "polygon_pixels: needs >= 3 vertices, got ", rows.size(),
           " rows and ", cols.size(), " cols");
  // skimage.draw._polygon: minr = int(max(0, r.min())), maxr = int(ceil(r.max())), same for cols
  const auto [rmin, rmax] = std::minmax_element(rows.begin(), rows.end());
  const auto [cmin, cmax] = std::minmax_element(cols.begin(), cols.end());
  const int64_t r0 = static_cast<int64_t>(std::max(0.0, *rmin)), r1 = static_cast<int64_t>(std::ceil(*rmax));
  const int64_t c0 = static_cast<int64_t>(std::max(0.0, *cmin)), c1 = static_cast<int64_t>(std::ceil(*cmax));
  std::vector<Pixel> out;
  for (int64_t r = r0; r <= r1; ++r)
    for (int64_t c = c0; c <= c1; ++c)
      if (point_in_polygon(cols, rows, static_cast<double>(c), static_cast<double>(r))) out.push_back({r, c});
  return out;
}

std::vector<Pixel> ego_footprint_pixels(double length, double width, double shift) {
  // reference: pts = [[-H/2+0.5, W/2], [H/2+0.5, W/2], [H/2+0.5, -W/2], [-H/2+0.5, -W/2]] (forward, left);
  // (pts - bx) / dx, then polygon(rows = forward, cols = left)
  const double fwd[4] = {-length / 2 + shift, length / 2 + shift, length / 2 + shift, -length / 2 + shift};
  const double left[4] = {width / 2, width / 2, -width / 2, -width / 2};
  std::vector<double> rows, cols;
  for (int i = 0; i < 4; ++i) {
    rows.push_back((fwd[i] - kBevStart) / kBevResolution);
    cols.push_back((left[i] - kBevStart) / kBevResolution);
  }
  return polygon_pixels(rows, cols);
}

torch::Tensor rasterize_obstacles(const std::vector<BevBox>& boxes) {
  torch::Tensor grid = torch::zeros({kBevCells, kBevCells}, torch::kUInt8);
  uint8_t* g = grid.data_ptr<uint8_t>();
  for (const BevBox& b : boxes) {
    // nuScenes Box.bottom_corners() order: (+l, -w), (+l, +w), (-l, +w), (-l, -w) halves, rotated by yaw
    const double cx[4] = {b.length / 2, b.length / 2, -b.length / 2, -b.length / 2};
    const double cy[4] = {-b.width / 2, b.width / 2, b.width / 2, -b.width / 2};
    const double cs = std::cos(b.yaw), sn = std::sin(b.yaw);
    double px[4], py[4];
    for (int i = 0; i < 4; ++i) {
      px[i] = b.x + cs * cx[i] - sn * cy[i];
      py[i] = b.y + sn * cx[i] + cs * cy[i];
    }
    std::vector<double> vr(4), vc(4);
    for (int i = 0; i < 4; ++i) {
      // np.round (half to even) of (p - bev_start + res / 2) / res; rows from x (forward), cols from y (left)
      vr[i] = std::nearbyint((px[i] - kBevStart + kBevResolution / 2) / kBevResolution);
      vc[i] = std::nearbyint((py[i] - kBevStart + kBevResolution / 2) / kBevResolution);
    }
    const auto [rmin, rmax] = std::minmax_element(vr.begin(), vr.end());
    const auto [cmin, cmax] = std::minmax_element(vc.begin(), vc.end());
    for (int64_t r = std::max<int64_t>(0, static_cast<int64_t>(*rmin));
         r <= std::min<int64_t>(kBevCells - 1, static_cast<int64_t>(*rmax)); ++r)
      for (int64_t c = std::max<int64_t>(0, static_cast<int64_t>(*cmin));
           c <= std::min<int64_t>(kBevCells - 1, static_cast<int64_t>(*cmax)); ++c)
        if (inside_or_on(vc, vr, static_cast<double>(c), static_cast<double>(r))) g[r * kBevCells + c] = 1;
    for (int i = 0, j = 3; i < 4; j = i++)
      draw_line(g, static_cast<int64_t>(vr[j]), static_cast<int64_t>(vc[j]), static_cast<int64_t>(vr[i]),
                static_cast<int64_t>(vc[i]));
  }
  return grid.to(torch::kBool);
}

std::array<float, 2> lidar_to_bev(float x, float y, bool mirrored) {
  // reference: traj * [-1, 1] then swap -> (y, -x); PlanningMetric_3 negates x twice -> (y, x)
  return {y, mirrored ? x : -x};
}

bool footprint_collides(float forward, float left, const std::vector<Pixel>& footprint, const torch::Tensor& occ) {
  check_occ_step(occ);
  const float fr = forward / static_cast<float>(kBevResolution);  // float32 tensor division
  const float fc = left / static_cast<float>(kBevResolution);
  for (const Pixel& p : footprint) {
    // numpy: float32 + int64 -> float64, astype(int32), clip
    const int64_t r = clip_cell(static_cast<double>(fr) + static_cast<double>(p[0]));
    const int64_t c = clip_cell(static_cast<double>(fc) + static_cast<double>(p[1]));
    if (occupied(occ, r, c)) return true;
  }
  return false;
}

bool point_collides(float forward, float left, const torch::Tensor& occ) {
  check_occ_step(occ);
  // yi = ((yy - bx[0]) / dx[0]).long(), xi = ((xx - bx[1]) / dx[1]).long(), float32, truncation toward zero
  const float fr = (forward - static_cast<float>(kBevStart)) / static_cast<float>(kBevResolution);
  const float fc = (left - static_cast<float>(kBevStart)) / static_cast<float>(kBevResolution);
  if (!(fr > -1.0f && fr < static_cast<float>(kBevCells)) || !(fc > -1.0f && fc < static_cast<float>(kBevCells)))
    return false;
  return occupied(occ, static_cast<int64_t>(fr), static_cast<int64_t>(fc));
}

PlanningEvaluator::PlanningEvaluator(PlanningOptions opts) : opts_(std::move(opts)) {
  SW_CHECK(!opts_.horizons_s.empty(), "PlanningEvaluator: no horizons");
  for (auto t : opts_.horizons_s) SW_CHECK(t >= 1, "PlanningEvaluator: horizon must be >= 1 s, got ", t);
  footprint_ = ego_footprint_pixels();
  for (auto t : opts_.horizons_s) {
    const auto n = static_cast<size_t>(2 * t);
    acc_.push_back({std::vector<double>(n, 0.0), std::vector<int64_t>(n, 0), std::vector<int64_t>(n, 0)});
  }
}

void PlanningEvaluator::add(const torch::Tensor& pred_in, const torch::Tensor& gt_in, const torch::Tensor& occ_in,
                            const std::string& what) {
  const int64_t need = 2 * *std::max_element(opts_.horizons_s.begin(), opts_.horizons_s.end());
  SW_CHECK_DATA(pred_in.dim() == 2 && pred_in.size(1) >= 2 && pred_in.size(0) >= need, what,
                ": predicted trajectory must be (>= ", need, ", 2), got ", pred_in.sizes());
  SW_CHECK_DATA(gt_in.dim() == 2 && gt_in.size(1) >= 2 && gt_in.size(0) >= need, what,
                ": ground-truth trajectory must be (>= ", need, ", 2), got ", gt_in.sizes());
  SW_CHECK_DATA(occ_in.dim() == 3 && occ_in.size(0) >= need && occ_in.size(1) == kBevCells &&
                    occ_in.size(2) == kBevCells,
                what, ": obstacle maps must be (>= ", need, ", 200, 200), got ", occ_in.sizes());
  const torch::Tensor pred = pred_in.narrow(1, 0, 2).to(torch::kCPU, torch::kFloat32).contiguous();
  const torch::Tensor gt = gt_in.narrow(1, 0, 2).to(torch::kCPU, torch::kFloat32).contiguous();
  SW_CHECK_DATA(torch::isfinite(pred).all().item<bool>() && torch::isfinite(gt).all().item<bool>(), what,
                ": trajectory contains NaN or inf");
  const torch::Tensor occ = occ_in.ne(0).to(torch::kCPU, torch::kUInt8).contiguous();
  const float* pp = pred.data_ptr<float>();
  const float* gp = gt.data_ptr<float>();
  const bool mirrored = opts_.admlp_variant;

  // GT footprint collisions do not depend on the horizon (the GT is never zeroed)
  std::vector<bool> gt_col(static_cast<size_t>(need));
  for (int64_t t = 0; t < need; ++t) {
    const auto b = lidar_to_bev(gp[2 * t], gp[2 * t + 1], mirrored);
    gt_col[static_cast<size_t>(t)] = footprint_collides(b[0], b[1], footprint_, occ[t]);
  }
  for (size_t h = 0; h < acc_.size(); ++h) {
    const int64_t n = 2 * opts_.horizons_s[h];
    bool zero = false;
    if (opts_.admlp_variant) {  // PlanningMetric_3: torch.max(torch.abs(trajs)) < 0.1 over the evaluated slice
      float m = 0;
      for (int64_t i = 0; i < 2 * n; ++i) m = std::max(m, std::abs(pp[i]));
      zero = m < 0.1f;
    }
    Acc& a = acc_[h];
    for (int64_t t = 0; t < n; ++t) {
      const float px = zero ? 0.f : pp[2 * t], py = zero ? 0.f : pp[2 * t + 1];
      const float dx = px - gp[2 * t], dy = py - gp[2 * t + 1];
      a.l2[static_cast<size_t>(t)] += static_cast<double>(std::sqrt(dx * dx + dy * dy));
      if (gt_col[static_cast<size_t>(t)]) continue;  // GT collides: adds 0, stays in the denominator
      const auto b = lidar_to_bev(px, py, mirrored);
      if (footprint_collides(b[0], b[1], footprint_, occ[t])) ++a.box_col[static_cast<size_t>(t)];
      if (!opts_.admlp_variant && point_collides(b[0], b[1], occ[t])) ++a.obj_col[static_cast<size_t>(t)];
    }
  }
  ++total_;
}

PlanningResult PlanningEvaluator::result() const {
  PlanningResult r;
  r.num_samples = total_;
  r.admlp_variant = opts_.admlp_variant;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (size_t h = 0; h < acc_.size(); ++h) {
    PlanningHorizon ph;
    ph.seconds = opts_.horizons_s[h];
    ph.steps = 2 * ph.seconds;
    const Acc& a = acc_[h];
    const double tot = static_cast<double>(total_);
    double sl2 = 0, sbox = 0, sobj = 0;
    for (int64_t t = 0; t < ph.steps; ++t) {
      const auto i = static_cast<size_t>(t);
      ph.l2_per_step.push_back(total_ ? a.l2[i] / tot : nan);
      ph.box_col_per_step.push_back(total_ ? static_cast<double>(a.box_col[i]) / tot : nan);
      ph.obj_col_per_step.push_back(total_ ? static_cast<double>(a.obj_col[i]) / tot : nan);
      sl2 += ph.l2_per_step.back();
      sbox += ph.box_col_per_step.back();
      sobj += ph.obj_col_per_step.back();
    }
    const double n = static_cast<double>(ph.steps);
    ph.l2_stp3 = sl2 / n;
    ph.col_stp3 = sbox / n;
    ph.obj_col_stp3 = sobj / n;
    ph.l2_uniad = ph.l2_per_step.back();
    ph.col_uniad = ph.box_col_per_step.back();
    ph.obj_col_uniad = ph.obj_col_per_step.back();
    r.horizons.push_back(std::move(ph));
  }
  return r;
}

namespace {
template <class F>
double mean_h(const std::vector<PlanningHorizon>& hs, F f) {
  if (hs.empty()) return std::numeric_limits<double>::quiet_NaN();
  double s = 0;
  for (const auto& h : hs) s += f(h);
  return s / static_cast<double>(hs.size());
}
}  // namespace

double PlanningResult::avg_l2_stp3() const { return mean_h(horizons, [](const auto& h) { return h.l2_stp3; }); }
double PlanningResult::avg_l2_uniad() const { return mean_h(horizons, [](const auto& h) { return h.l2_uniad; }); }
double PlanningResult::avg_col_stp3() const { return mean_h(horizons, [](const auto& h) { return h.col_stp3; }); }
double PlanningResult::avg_col_uniad() const { return mean_h(horizons, [](const auto& h) { return h.col_uniad; }); }
double PlanningResult::avg_obj_col_stp3() const {
  return mean_h(horizons, [](const auto& h) { return h.obj_col_stp3; });
}
double PlanningResult::avg_obj_col_uniad() const {
  return mean_h(horizons, [](const auto& h) { return h.obj_col_uniad; });
}

}  // namespace sw
