// ProcessGroupNCCL behind the Collective interface (compiled in for CUDA builds that find nccl.h).
#include "train/distributed.h"

#if defined(SW_WITH_CUDA) && __has_include(<nccl.h>)
#define USE_C10D_NCCL 1
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#define SW_HAVE_NCCL 1
#endif

#include "core/error.h"

namespace sw {

#ifdef SW_HAVE_NCCL
namespace {

class NcclCollective : public Collective {
 public:
  NcclCollective(const DistEnv& env, int device) : rank_(env.rank), size_(env.world_size) {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(env.master_port);
    so.isServer = env.rank == 0;
    so.numWorkers = env.world_size;
    so.waitWorkers = true;
    so.timeout = std::chrono::seconds(120);
    auto store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
    auto opts = c10d::ProcessGroupNCCL::Options::create();
    pg_ = c10::make_intrusive<c10d::ProcessGroupNCCL>(store, env.rank, env.world_size, opts);
    (void)device;
  }
  int rank() const override { return rank_; }
  int world_size() const override { return size_; }
  std::string backend() const override { return "nccl"; }
  void allreduce_sum(std::vector<torch::Tensor>& tensors) override { pg_->allreduce(tensors)->wait(); }
  void broadcast(std::vector<torch::Tensor>& tensors, int root) override {
    c10d::BroadcastOptions o;
    o.rootRank = root;
    pg_->broadcast(tensors, o)->wait();
  }
  void barrier() override { pg_->barrier()->wait(); }

 private:
  int rank_, size_;
  c10::intrusive_ptr<c10d::ProcessGroupNCCL> pg_;
};

}  // namespace

bool have_nccl() { return true; }
std::unique_ptr<Collective> make_nccl_collective(const DistEnv& env, int device) {
  return std::make_unique<NcclCollective>(env, device);
}
#else
bool have_nccl() { return false; }
std::unique_ptr<Collective> make_nccl_collective(const DistEnv&, int) {
  SW_THROW(Error, "this build has no NCCL backend (needs a CUDA LibTorch and nccl.h)");
}
#endif

}  // namespace sw
