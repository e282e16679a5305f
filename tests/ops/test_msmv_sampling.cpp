// msmv_sampling (docs/model.md §12) against a naive per-point scalar loop, values and gradients.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "ops/msmv_sampling.h"

namespace {

using sw::ops::msmv_sampling;

// Scalar reference written directly from the spec's pseudocode.
double naive_bil(const torch::Tensor& f, int64_t b, int64_t v, int64_t c, double y, double x) {
  const int64_t h = f.size(2), w = f.size(3);
  if (!(y > -1 && y < h && x > -1 && x < w)) return 0.0;
  const double y0 = std::floor(y), x0 = std::floor(x);
  double s = 0;
  auto a = f.accessor<double, 5>();
  for (int dy = 0; dy <= 1; ++dy)
    for (int dx = 0; dx <= 1; ++dx) {
      const int64_t yy = static_cast<int64_t>(y0) + dy, xx = static_cast<int64_t>(x0) + dx;
      if (yy < 0 || yy >= h || xx < 0 || xx >= w) continue;
      const double wy = dy ? (y - y0) : 1 - (y - y0);
      const double wx = dx ? (x - x0) : 1 - (x - x0);
      s += wy * wx * a[b][v][yy][xx][c];
    }
  return s;
}

torch::Tensor naive(const std::vector<torch::Tensor>& feats, const torch::Tensor& loc, const torch::Tensor& w) {
  const int64_t bk = loc.size(0), q = loc.size(1), p = loc.size(2), c = feats[0].size(4), nv = feats[0].size(1);
  auto out = torch::zeros({bk, q, c, p}, torch::kFloat64);
  auto la = loc.accessor<double, 4>();
  auto wa = w.accessor<double, 4>();
  auto oa = out.accessor<double, 4>();
  for (int64_t b = 0; b < bk; ++b)
    for (int64_t iq = 0; iq < q; ++iq)
      for (int64_t ic = 0; ic < c; ++ic)
        for (int64_t ip = 0; ip < p; ++ip) {
          const int64_t v = std::llround(la[b][iq][ip][2] * (nv - 1));
          double s = 0;
          for (size_t l = 0; l < feats.size(); ++l) {
            const double y = la[b][iq][ip][1] * (feats[l].size(2) - 1);
            const double x = la[b][iq][ip][0] * (feats[l].size(3) - 1);
            s += wa[b][iq][ip][static_cast<int64_t>(l)] * naive_bil(feats[l], b, v, ic, y, x);
          }
          oa[b][iq][ic][ip] = s;
        }
  return out;
}

struct Problem {
  std::vector<torch::Tensor> feats;
  torch::Tensor loc, w;
};

Problem make_problem(int64_t seed) {
  torch::manual_seed(seed);
  const int64_t bk = 2, nv = 3, q = 5, p = 4, c = 3;
  const std::vector<std::pair<int64_t, int64_t>> sizes = {{7, 9}, {4, 5}, {2, 3}};
  Problem pr;
  for (auto [h, w] : sizes) pr.feats.push_back(torch::randn({bk, nv, h, w, c}, torch::kFloat64));
  // u, v in (-0.3, 1.3): covers inside, the 1-pixel border band and fully outside points
  auto uv = torch::rand({bk, q, p, 2}, torch::kFloat64) * 1.6 - 0.3;
  auto view = torch::randint(0, nv, {bk, q, p, 1}).to(torch::kFloat64) / (nv - 1);
  pr.loc = torch::cat({uv, view}, -1);
  pr.w = torch::rand({bk, q, p, static_cast<int64_t>(sizes.size())}, torch::kFloat64);
  return pr;
}

TEST(MsmvSampling, MatchesScalarLoop) {
  for (int64_t seed : {1, 2, 3}) {
    auto pr = make_problem(seed);
    auto got = msmv_sampling(pr.feats, pr.loc, pr.w);
    auto ref = naive(pr.feats, pr.loc, pr.w);
    ASSERT_EQ(got.sizes(), ref.sizes());
    EXPECT_LT((got - ref).abs().max().item<double>(), 1e-12) << "seed " << seed;
  }
}

TEST(MsmvSampling, BorderRuleAndZeroPadding) {
  // A 1-view 2x2 map of ones; the single level covers x, y in [0, 1] pixels.
  auto f = torch::ones({1, 1, 2, 2, 1}, torch::kFloat64);
  auto w = torch::ones({1, 4, 1, 1}, torch::kFloat64);
  // u = x / (W-1): x = -0.5 (inside the 1-pixel band: half the taps exist), x = -1 (outside: 0),
  // x = 0.5 (fully inside: 1), x = 1.5 (band on the right: 0.5).
  auto loc = torch::tensor({-0.5, 0.5, 0.0, -1.0, 0.5, 0.0, 0.5, 0.5, 0.0, 1.5, 0.5, 0.0}, torch::kFloat64)
                 .reshape({1, 4, 1, 3});
  auto out = msmv_sampling({f}, loc, w).flatten();
  EXPECT_NEAR(out[0].item<double>(), 0.5, 1e-12);
  EXPECT_NEAR(out[1].item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(out[2].item<double>(), 1.0, 1e-12);
  EXPECT_NEAR(out[3].item<double>(), 0.5, 1e-12);
}

TEST(MsmvSampling, ViewRoundingSelectsView) {
  // view coordinate 0.49 * (3-1) = 0.98 -> view 1; 0.76 * 2 = 1.52 -> view 2
  auto f = torch::arange(3, torch::kFloat64).reshape({1, 3, 1, 1, 1}).expand({1, 3, 2, 2, 1}).contiguous();
  auto loc = torch::tensor({0.5, 0.5, 0.49, 0.5, 0.5, 0.76}, torch::kFloat64).reshape({1, 2, 1, 3});
  auto out = msmv_sampling({f}, loc, torch::ones({1, 2, 1, 1}, torch::kFloat64)).flatten();
  EXPECT_NEAR(out[0].item<double>(), 1.0, 1e-12);
  EXPECT_NEAR(out[1].item<double>(), 2.0, 1e-12);
}

TEST(MsmvSampling, GradientsMatchFiniteDifferences) {
  auto pr = make_problem(7);
  for (auto& f : pr.feats) f.requires_grad_(true);
  auto loc = pr.loc.clone().requires_grad_(true);
  auto w = pr.w.clone().requires_grad_(true);
  torch::manual_seed(11);
  auto probe = torch::randn({2, 5, 3, 4}, torch::kFloat64);  // random linear functional of the output
  (msmv_sampling(pr.feats, loc, w) * probe).sum().backward();

  auto objective = [&](const std::vector<torch::Tensor>& feats, const torch::Tensor& l, const torch::Tensor& ww) {
    return (naive(feats, l, ww) * probe).sum().item<double>();
  };
  const double eps = 1e-6;
  std::vector<torch::Tensor> base_feats;
  for (auto& f : pr.feats) base_feats.push_back(f.detach().clone());
  auto base_loc = pr.loc.clone(), base_w = pr.w.clone();

  // location u and v gradients for every point (the view coordinate has none)
  auto gl = loc.grad();
  int checked_nonzero = 0;
  for (int64_t b = 0; b < 2; ++b)
    for (int64_t q = 0; q < 5; ++q)
      for (int64_t p = 0; p < 4; ++p)
        for (int64_t k = 0; k < 2; ++k) {
          auto lp = base_loc.clone(), lm = base_loc.clone();
          lp[b][q][p][k] += eps;
          lm[b][q][p][k] -= eps;
          const double fd = (objective(base_feats, lp, base_w) - objective(base_feats, lm, base_w)) / (2 * eps);
          EXPECT_NEAR(gl[b][q][p][k].item<double>(), fd, 1e-5) << b << q << p << k;
          if (std::abs(fd) > 1e-3) ++checked_nonzero;
        }
  EXPECT_GT(checked_nonzero, 20);
  EXPECT_EQ(gl.select(3, 2).abs().max().item<double>(), 0.0);

  // level weights (the output is linear in them)
  auto gw = w.grad();
  for (int64_t i = 0; i < 12; ++i) {
    const int64_t b = i % 2, q = i % 5, p = i % 4, l = i % 3;
    auto wp = base_w.clone(), wm = base_w.clone();
    wp[b][q][p][l] += eps;
    wm[b][q][p][l] -= eps;
    const double fd = (objective(base_feats, base_loc, wp) - objective(base_feats, base_loc, wm)) / (2 * eps);
    EXPECT_NEAR(gw[b][q][p][l].item<double>(), fd, 1e-6);
  }

  // features: every element of the coarsest level and a sample of level 0
  for (int lvl : {0, 2}) {
    auto g = pr.feats[lvl].grad().flatten();
    const int64_t n = g.numel();
    for (int64_t i = 0; i < n; i += (lvl == 0 ? 7 : 1)) {
      auto fp = base_feats, fm = base_feats;
      fp[lvl] = base_feats[lvl].clone();
      fm[lvl] = base_feats[lvl].clone();
      fp[lvl].view({-1})[i] += eps;
      fm[lvl].view({-1})[i] -= eps;
      const double fd = (objective(fp, base_loc, base_w) - objective(fm, base_loc, base_w)) / (2 * eps);
      EXPECT_NEAR(g[i].item<double>(), fd, 1e-6) << "level " << lvl << " element " << i;
    }
  }
}

TEST(MsmvSampling, Float32AndShapeChecks) {
  auto pr = make_problem(5);
  std::vector<torch::Tensor> f32;
  for (auto& f : pr.feats) f32.push_back(f.to(torch::kFloat32));
  auto out = msmv_sampling(f32, pr.loc.to(torch::kFloat32), pr.w.to(torch::kFloat32));
  EXPECT_EQ(out.scalar_type(), torch::kFloat32);
  EXPECT_LT((out.to(torch::kFloat64) - naive(pr.feats, pr.loc, pr.w)).abs().max().item<double>(), 1e-5);
  EXPECT_ANY_THROW(msmv_sampling(f32, pr.loc, pr.w.slice(3, 0, 2)));
}

}  // namespace
