#include "train/distributed.h"

#include <torch/torch.h>

#include <cstdlib>

#include "core/error.h"
#include "core/strings.h"

namespace sw {

// Backend factories live in their own translation units (distributed_gloo.cpp, distributed_nccl.cpp), each
// compiled to a real implementation only when its headers exist.
std::unique_ptr<Collective> make_gloo_collective(const DistEnv& env);
std::unique_ptr<Collective> make_nccl_collective(const DistEnv& env, int device_index);
bool have_gloo();
bool have_nccl();

namespace {
int env_int(const char* name, int fallback, int lo) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  long x = std::strtol(v, &end, 10);
  if (*end != '\0' || x < lo || x > 1 << 20) SW_THROW(ConfigError, "environment variable ", name, "='", v, "' is not a valid integer");
  return static_cast<int>(x);
}
}  // namespace

DistEnv DistEnv::from_env() {
  DistEnv e;
  e.world_size = env_int("WORLD_SIZE", 1, 1);
  e.rank = env_int("RANK", 0, 0);
  e.local_rank = env_int("LOCAL_RANK", e.rank, 0);
  e.master_port = env_int("MASTER_PORT", 29500, 1);
  if (const char* a = std::getenv("MASTER_ADDR"); a && *a) e.master_addr = a;
  if (e.rank >= e.world_size) SW_THROW(ConfigError, "RANK=", e.rank, " must be smaller than WORLD_SIZE=", e.world_size);
  if (e.master_port > 65535) SW_THROW(ConfigError, "MASTER_PORT=", e.master_port, " is not a TCP port");
  return e;
}

std::vector<std::string> available_backends() {
  std::vector<std::string> out;
  if (have_gloo()) out.push_back("gloo");
  if (have_nccl()) out.push_back("nccl");
  return out;
}

std::unique_ptr<Collective> make_collective(const DistEnv& env, const torch::Device& device, const std::string& backend) {
  if (!env.enabled()) return std::make_unique<LocalCollective>();
  std::string b = backend;
  if (b == "auto") b = device.is_cuda() ? "nccl" : "gloo";
  if (b == "gloo" && have_gloo()) return make_gloo_collective(env);
  if (b == "nccl" && have_nccl()) return make_nccl_collective(env, device.has_index() ? device.index() : env.local_rank);
  SW_THROW(Error, "distributed backend '", b, "' is not available in this build (available: {",
           join(available_backends(), ", "), "})");
}

void broadcast_module(Collective& c, torch::nn::Module& module) {
  if (c.world_size() == 1) return;
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> ts;
  for (auto& p : module.parameters(true)) ts.push_back(p);
  for (auto& b : module.buffers(true)) ts.push_back(b);
  // one tensor at a time keeps dtype differences (int64 buffers) simple; this runs once per run
  for (auto& t : ts) {
    std::vector<torch::Tensor> one{t};
    c.broadcast(one, 0);
  }
}

void allreduce_gradients(Collective& c, torch::nn::Module& module, int64_t bucket_bytes) {
  if (c.world_size() == 1) return;
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> grads;
  for (auto& p : module.parameters(true))
    if (p.requires_grad()) {
      if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
      grads.push_back(p.grad());
    }
  const double inv = 1.0 / c.world_size();
  size_t i = 0;
  while (i < grads.size()) {
    // a bucket: consecutive gradients of one dtype and device up to bucket_bytes
    std::vector<torch::Tensor> bucket{grads[i]};
    int64_t bytes = grads[i].numel() * grads[i].element_size();
    size_t j = i + 1;
    while (j < grads.size() && bytes < bucket_bytes && grads[j].scalar_type() == grads[i].scalar_type() &&
           grads[j].device() == grads[i].device()) {
      bytes += grads[j].numel() * grads[j].element_size();
      bucket.push_back(grads[j++]);
    }
    std::vector<torch::Tensor> flats;
    for (auto& g : bucket) flats.push_back(g.reshape({-1}));
    std::vector<torch::Tensor> flat{torch::cat(flats)};
    c.allreduce_sum(flat);
    flat[0].mul_(inv);
    int64_t off = 0;
    for (auto& g : bucket) {
      g.copy_(flat[0].narrow(0, off, g.numel()).view_as(g));
      off += g.numel();
    }
    i = j;
  }
}

std::string parameter_hash(const torch::nn::Module& module) {
  std::string bytes;
  for (const auto& p : module.named_parameters(true)) {
    auto t = p.value().detach().cpu().contiguous();
    bytes.append(p.key());
    bytes.append(static_cast<const char*>(t.data_ptr()), t.numel() * t.element_size());
  }
  return fnv1a_hex(bytes);
}

}  // namespace sw
