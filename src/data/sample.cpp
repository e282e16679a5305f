// Batch collation (see sample.h).
#include "data/sample.h"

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

SampleBatch model_inputs_to(SampleBatch b, const torch::Device& d) {
  for (torch::Tensor* t : {&b.images, &b.ego2img, &b.ego_state})
    if (t->defined()) *t = t->to(d, /*non_blocking=*/true);
  return b;
}

}  // namespace sw
