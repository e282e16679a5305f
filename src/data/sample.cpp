// Batch collation (see sample.h).
#include "data/sample.h"

#include <c10/core/DeviceGuard.h>

#include "core/error.h"

namespace sw {

namespace {
torch::Tensor stack_field(const std::vector<LoadedSample>& s, torch::Tensor LoadedSample::*f, const char* name,
                          bool optional) {
  size_t defined = 0;
  for (const auto& x : s) defined += (x.*f).defined();
  if (defined == 0 && optional) return {};
  SW_CHECK(defined == s.size(), "collate: field '", name, "' is defined in ", defined, " of ", s.size(), " samples");
  std::vector<torch::Tensor> v;
  for (const auto& x : s) {
    SW_CHECK((x.*f).sizes() == (s[0].*f).sizes(), "collate: field '", name, "' of sample ", x.token, " has shape ",
             (x.*f).sizes(), ", sample ", s[0].token, " has ", (s[0].*f).sizes());
    v.push_back(x.*f);
  }
  if (v.size() == 1) return v[0].unsqueeze(0);  // a view: no copy of the (30, 3, H, W) images for batch 1
  return torch::stack(v);
}
}  // namespace

SampleBatch collate(const std::vector<LoadedSample>& samples) {
  SW_CHECK(!samples.empty(), "collate: empty batch");
  SampleBatch b;
  b.images = stack_field(samples, &LoadedSample::images, "images", true);
  b.ego2img = stack_field(samples, &LoadedSample::ego2img, "ego2img", false);
  b.ego2lidar = stack_field(samples, &LoadedSample::ego2lidar, "ego2lidar", false);
  b.ego_state = stack_field(samples, &LoadedSample::ego_state, "ego_state", false);
  b.traj = stack_field(samples, &LoadedSample::traj, "traj", false);
  b.traj_mask = stack_field(samples, &LoadedSample::traj_mask, "traj_mask", false);
  b.fut2cur = stack_field(samples, &LoadedSample::fut2cur, "fut2cur", false);
  b.occ = stack_field(samples, &LoadedSample::occ, "occ", true);
  for (const auto& s : samples) {
    b.tokens.push_back(s.token);
    b.scenes.push_back(s.scene);
    b.image_paths.push_back(s.image_paths);
  }
  return b;
}

void attach_gt_points(SampleBatch& b, bool reference) {
  SW_CHECK(b.occ.defined(), "attach_gt_points: the batch has no Occ3D grids (is data.occ_root right?)");
  SW_CHECK(b.fut2cur.defined() && b.fut2cur.size(0) == b.occ.size(0),
           "attach_gt_points: fut2cur must have one (F, 4, 4) block per sample of occ");
  const int64_t B = b.occ.size(0), F1 = b.occ.size(1);
  b.gt_stacked.clear();
  b.gt_frames.clear();
  for (int64_t i = 0; i < B; ++i) {
    std::vector<OccPoints> frames;
    for (int64_t t = 0; t < F1; ++t)
      frames.push_back(reference ? reference::occ_points(b.occ[i][t]) : occ_points(b.occ[i][t]));
    // the loader's stacked GT reuses the frames; the reference scans the grids again, as it always did
    b.gt_stacked.push_back(reference ? reference::stacked_gt(b.occ[i], b.fut2cur[i], /*temporal_filter=*/true)
                                     : stacked_gt(frames, b.fut2cur[i], /*temporal_filter=*/true));
    b.gt_frames.push_back(std::move(frames));
  }
}

bool can_pin_memory() {
  static const bool ok = torch::cuda::is_available();
  return ok;
}

SampleBatch pin_batch(SampleBatch b, int cuda_device) {
  if (!can_pin_memory()) return b;
  const c10::DeviceGuard on_device(torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(cuda_device)));
  auto pin = [](torch::Tensor& t) {
    if (t.defined() && t.device().is_cpu() && !t.is_pinned()) t = t.pin_memory();
  };
  for (torch::Tensor* t : {&b.images, &b.ego2img, &b.ego2lidar, &b.ego_state, &b.traj, &b.traj_mask, &b.fut2cur, &b.occ})
    pin(*t);
  auto pin_points = [&](OccPoints& p) {
    pin(p.points);
    pin(p.labels);
    pin(p.stamps);
  };
  for (auto& p : b.gt_stacked) pin_points(p);
  for (auto& frames : b.gt_frames)
    for (auto& p : frames) pin_points(p);
  return b;
}

SampleBatch model_inputs_to(SampleBatch b, const torch::Device& d) {
  for (torch::Tensor* t : {&b.images, &b.ego2img, &b.ego_state})
    if (t->defined()) *t = t->to(d, /*non_blocking=*/true);
  return b;
}

}  // namespace sw
