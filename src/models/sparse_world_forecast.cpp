// State-Conditioned Forecasting and planning (docs/model.md §5.3): SparseWorldImpl::forecast.
#include "core/error.h"
#include "models/point_coder.h"
#include "models/sparse_world.h"

namespace sw {

StampRows StampRows::make(const torch::Tensor& stamps, int64_t num_future, const torch::Device& device) {
  SW_CHECK(stamps.defined() && stamps.dim() == 1, "StampRows: stamps must be (N,)");
  const auto s = stamps.to(torch::kCPU, torch::kLong);
  StampRows r;
  for (int64_t k = 0; k <= num_future; ++k) {
    r.cpu.push_back(torch::nonzero(s == k).flatten());
    r.device.push_back(r.cpu.back().to(device));
  }
  return r;
}

void SparseWorldImpl::forecast(const SparseWorldInputs& in, SparseWorldOutput& out) {
  const int64_t k_steps = in.forecast_steps, f = cfg_.num_future_frames(), n = cfg_.total_queries();
  const int64_t r = cfg_.num_refines.back();
  const auto& x = out.query_feat;
  const int64_t b = x.size(0);
  SW_CHECK(k_steps >= 0 && k_steps <= f, "SparseWorld: forecast_steps ", k_steps, " not in [0, ", f, "]");
  const bool extra = in.extra_plan_step && cfg_.extra_plan_step && k_steps < f;
  out.traj = torch::zeros({b, 0, 2}, x.options());
  if (k_steps == 0 && !extra) return;

  SW_CHECK(in.stamps.defined() && in.stamps.dim() == 1 && in.stamps.size(0) == n,
           "SparseWorld: forecasting needs stamps of shape (", n, ")");
  const auto dev = x.device();
  StampRows local;
  const StampRows* rows = in.stamp_rows;
  if (!rows) {
    local = StampRows::make(in.stamps, f, dev);
    rows = &local;
  }
  SW_CHECK(static_cast<int64_t>(rows->cpu.size()) == f + 1 && rows->device.size() == rows->cpu.size(),
           "SparseWorld: stamp_rows has ", rows->cpu.size(), " stamps, the model forecasts ", f, " frames");
  const std::vector<torch::Tensor>& idx = rows->cpu;  // idx[k] = queries with stamp k, ascending (docs/model.md §5.3)
  const std::vector<torch::Tensor>& idx_dev = rows->device;
  // Either the configured schedule, or every query current (train.scheduling: none, "no temporal difference":
  // all N queries forecast every future frame and no query joins later).
  const bool all_current = idx[0].size(0) == n;
  for (int64_t k = 0; k <= f && !all_current; ++k) {
    const int64_t want = k == 0 ? cfg_.num_query : cfg_.num_fu_query[k - 1];
    SW_CHECK(idx[k].size(0) == want, "SparseWorld: ", idx[k].size(0), " queries carry stamp ", k,
             ", the schedule needs ", want, " (or all ", n, " stamp 0)");
  }
  const auto& pts_final = out.layer_points.back();  // (B, N, R, 3)

  auto cur_index = idx[0];
  auto qf = x.index_select(1, idx_dev[0]);                    // Q-hat (B, M, D)
  auto pf = pts_final.index_select(1, idx_dev[0]).detach();   // Pi-hat (B, M, R, 3)
  auto theta = torch::zeros({b, idx[0].size(0), r, 1}, x.options());
  const auto ego_point = torch::full({3}, 0.5, x.options());      // (0, 0, 2.2) m
  auto q_prev = out.ego_feat;
  std::vector<torch::Tensor> trajs;
  for (int64_t k = 0; k < k_steps; ++k) {
    // 1. ego state of this step (reference: always from the initial ego feature) [PAPER!=CODE]
    const auto q_in = cfg_.ego_query_recurrence ? q_prev : out.ego_feat;
    const auto q = ego_cross_attn(q_in, ego_point, qf.detach(), pf.detach());
    q_prev = q;
    // 2. planning
    ForecastStep step;
    step.traj = traj_head->forward(q);  // (B, 1, 2)
    trajs.push_back(step.traj);
    // 3. scene augmentation with the stamp-(k+1) queries
    const auto& add = idx[k + 1];
    qf = torch::cat({qf, x.index_select(1, idx_dev[k + 1])}, 1);
    pf = torch::cat({pf, pts_final.index_select(1, idx_dev[k + 1])}, 1).detach();
    const double tval = cfg_.scf_time == ScfTime::kFlag ? 0.5 : 0.5 * static_cast<double>(k + 1);  // [compat] scf_time
    theta = torch::cat({theta, torch::full({b, add.size(0), r, 1}, tval, x.options())}, 1);
    cur_index = torch::cat({cur_index, add});
    const int64_t m = qf.size(1);
    // 4. conditioning (additive accumulation across steps)
    if (cfg_.state_condition) qf = qf + q;
    if (cfg_.pe_4d) qf = qf + position_encoder->forward(torch::cat({pf, theta}, -1).flatten(2, 3));
    // 5. regression-guided migration
    auto delta = cfg_.reg_scale * reg_branch->forward(qf).view({b, m, r, 3});
    const auto logits = cls_branch->forward(qf).view({b, m, r, occ::kNumClasses});
    if (cfg_.velocity_term) {
      const auto vel = vel_branch->forward(qf).view({b, m, r, 2});
      const auto label = logits.argmax(-1, true);
      const auto moving = ((label >= 2) & (label <= 10)).to(vel.scalar_type());  // classes 2..10 "moving"
      delta = torch::cat({delta.narrow(-1, 0, 2) + vel * moving, delta.narrow(-1, 2, 1)}, -1);
    }
    pf = normalise_points(denormalise_points(pf, cfg_.pc_range).mean(2, true) + delta, cfg_.pc_range);
    step.logits = logits;
    step.points = pf;
    step.query_index = cur_index;
    out.forecasts.push_back(std::move(step));
  }
  if (!trajs.empty()) out.traj = torch::cat(trajs, 1);
  if (extra) {
    // [QUIRK] query point (0, 0, 0) normalised = (-40, -40, -1) m; keys and points NOT detached
    const auto q_in = cfg_.ego_query_recurrence ? q_prev : out.ego_feat;
    const auto q = ego_cross_attn(q_in, torch::zeros({3}, x.options()), qf, pf);
    out.traj_extra = traj_head->forward(q);
  }
}

}  // namespace sw
