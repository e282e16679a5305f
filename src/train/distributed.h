// Multi-process data parallelism on c10d: one process per device, rendezvous through a TCPStore from
// torchrun's environment (RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR, MASTER_PORT); ProcessGroupGloo on CPU,
// ProcessGroupNCCL on CUDA. Library code sees only the Collective interface.
#pragma once
#include <torch/nn/module.h>

#include <memory>
#include <string>
#include <vector>

namespace sw {

struct DistEnv {
  int rank = 0;
  int world_size = 1;
  int local_rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  bool enabled() const { return world_size > 1; }
  /// Reads torchrun's variables; absent variables mean a single process. Throws ConfigError on bad values.
  static DistEnv from_env();
};

/// Collective operations of one process group (all tensors must live on the group's device).
class Collective {
 public:
  virtual ~Collective() = default;
  virtual int rank() const = 0;
  virtual int world_size() const = 0;
  virtual std::string backend() const = 0;
  /// In-place sum over ranks.
  virtual void allreduce_sum(std::vector<torch::Tensor>& tensors) = 0;
  /// In-place copy of `root`'s tensors to every rank.
  virtual void broadcast(std::vector<torch::Tensor>& tensors, int root) = 0;
  virtual void barrier() = 0;
};

/// A single-process stand-in: every operation is the identity.
class LocalCollective : public Collective {
 public:
  int rank() const override { return 0; }
  int world_size() const override { return 1; }
  std::string backend() const override { return "none"; }
  void allreduce_sum(std::vector<torch::Tensor>&) override {}
  void broadcast(std::vector<torch::Tensor>&, int) override {}
  void barrier() override {}
};

/// Create the process group for `env` on `device` ("gloo" for CPU, "nccl" for CUDA; "auto" picks).
/// With world_size 1 returns a LocalCollective. Throws sw::Error when the backend is not compiled in.
std::unique_ptr<Collective> make_collective(const DistEnv& env, const torch::Device& device,
                                            const std::string& backend = "auto");

/// Backends compiled into this build, e.g. {"gloo", "nccl"}.
std::vector<std::string> available_backends();

/// Copy rank 0's parameters and buffers to every rank (initial synchronisation).
void broadcast_module(Collective& c, torch::nn::Module& module);

/// Average the gradients of `module` over ranks, in flat buckets of about `bucket_bytes`.
void allreduce_gradients(Collective& c, torch::nn::Module& module, int64_t bucket_bytes = 25 << 20);

/// FNV hash of every parameter's bytes (to show in the log that all ranks hold identical weights).
std::string parameter_hash(const torch::nn::Module& module);

}  // namespace sw
