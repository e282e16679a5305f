#include "deploy/inference_path.h"

#include "core/error.h"
#include "io/checkpoint_file.h"
#include "models/tass.h"

namespace sw {

SparseWorld load_inference_model(const Config& cfg, const std::string& checkpoint, const torch::Device& device) {
  SparseWorld model(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
  CheckpointReader r(checkpoint);
  r.load_module("model/", *model);
  model->to(device);
  model->eval();
  return model;
}

InferenceSettings inference_settings(SparseWorld& model, const Config& cfg) {
  InferenceSettings s;
  // as evaluate_model(): stamps recomputed from the checkpoint's TASS matrix (docs/model.md §7.3)
  const std::vector<int64_t> caps = cfg.model.stamp_capacities();
  TemporalScheduler sched(cfg.train.scheduling, caps);
  sched.counts().copy_(model->num_stamps_all.to(torch::kCPU));
  s.stamps = stamps_tensor(sched.assign(), torch::kCPU);
  s.forecast_steps = cfg.model.num_future_frames();
  s.temporal_mask = true;
  s.vox = VoxelizeOptions::from_config(cfg.model.pc_range, cfg.model.voxel_size, cfg.eval);
  s.thresholds = threshold_tensor(s.vox, torch::kCPU);
  return s;
}

torch::Tensor voxelize_traceable(const torch::Tensor& logits, const torch::Tensor& points_norm,
                                 const VoxelizeOptions& opts, const torch::Tensor& thresholds) {
  SW_CHECK(logits.dim() == 3 && logits.size(2) == opts.num_classes() && thresholds.numel() == opts.num_classes(),
           "voxelize_traceable: logits ", logits.sizes(), ", ", thresholds.numel(), " thresholds, ", opts.num_classes(),
           " classes");
  return voxelize_with_thresholds(logits, points_norm, opts, thresholds.to(logits.device(), torch::kFloat32));
}

InferenceResult postprocess(const SparseWorldOutput& out, const InferenceSettings& s, bool traceable) {
  const auto& logits = out.layer_logits.back();  // (B, N, R, 17)
  const auto& points = out.layer_points.back();
  SW_CHECK(static_cast<int64_t>(out.forecasts.size()) == s.forecast_steps, "inference: the model ran ",
           out.forecasts.size(), " forecast steps, expected ", s.forecast_steps);
  const auto current_rows = torch::nonzero(s.stamps == 0).reshape({-1}).to(logits.device());
  const int64_t b = logits.size(0);
  std::vector<torch::Tensor> per_sample;
  for (int64_t i = 0; i < b; ++i) {
    std::vector<torch::Tensor> grids;
    auto vox = [&](const torch::Tensor& l, const torch::Tensor& p) {
      return traceable ? voxelize_traceable(l, p, s.vox, s.thresholds) : voxelize_occupancy(l, p, s.vox);
    };
    grids.push_back(vox(logits[i].index_select(0, current_rows), points[i].index_select(0, current_rows)));
    for (const auto& f : out.forecasts) grids.push_back(vox(f.logits[i], f.points[i]));
    per_sample.push_back(torch::stack(grids));
  }
  InferenceResult r;
  r.occupancy = torch::stack(per_sample);
  r.trajectory = torch::cumsum(out.traj, 1);
  return r;
}

namespace {
SparseWorldInputs make_inputs(const torch::Tensor& ego2img, const torch::Tensor& ego_state,
                              const InferenceSettings& s) {
  SparseWorldInputs in;
  in.ego2img = ego2img;
  in.ego_state = ego_state;
  in.stamps = s.stamps.to(ego_state.device());
  in.temporal_mask = s.temporal_mask;
  in.forecast_steps = s.forecast_steps;
  return in;
}
}  // namespace

InferenceResult run_inference(SparseWorld& model, const torch::Tensor& images, const torch::Tensor& ego2img,
                              const torch::Tensor& ego_state, const InferenceSettings& s, bool traceable) {
  return run_inference_head(model, model->extract_features(images), ego2img, ego_state, s, traceable);
}

InferenceResult run_inference_head(SparseWorld& model, const std::vector<torch::Tensor>& feats,
                                   const torch::Tensor& ego2img, const torch::Tensor& ego_state,
                                   const InferenceSettings& s, bool traceable) {
  auto in = make_inputs(ego2img, ego_state, s);
  return postprocess(model->forward_head(feats, in), s, traceable);
}

}  // namespace sw
