// ProcessGroupGloo behind the Collective interface (compiled in when the Gloo headers are present:
// Debian's libgloo-dev on CPU hosts).
#include "train/distributed.h"

#if __has_include(<gloo/transport/device.h>)
#define USE_C10D_GLOO 1
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#define SW_HAVE_GLOO 1
#endif

#include "core/error.h"

namespace sw {

#ifdef SW_HAVE_GLOO
namespace {

class GlooCollective : public Collective {
 public:
  explicit GlooCollective(const DistEnv& env) : rank_(env.rank), size_(env.world_size) {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(env.master_port);
    so.isServer = env.rank == 0;
    so.numWorkers = env.world_size;
    so.waitWorkers = true;
    so.timeout = std::chrono::seconds(120);
    auto store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
    auto opts = c10d::ProcessGroupGloo::Options::create(std::chrono::seconds(300));
    opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(env.master_addr));
    pg_ = c10::make_intrusive<c10d::ProcessGroupGloo>(store, env.rank, env.world_size, opts);
  }
  int rank() const override { return rank_; }
  int world_size() const override { return size_; }
  std::string backend() const override { return "gloo"; }
  void allreduce_sum(std::vector<torch::Tensor>& tensors) override { pg_->allreduce(tensors)->wait(); }
  void broadcast(std::vector<torch::Tensor>& tensors, int root) override {
    c10d::BroadcastOptions o;
    o.rootRank = root;
    pg_->broadcast(tensors, o)->wait();
  }
  void barrier() override { pg_->barrier()->wait(); }

 private:
  int rank_, size_;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg_;
};

}  // namespace

bool have_gloo() { return true; }
std::unique_ptr<Collective> make_gloo_collective(const DistEnv& env) { return std::make_unique<GlooCollective>(env); }
#else
bool have_gloo() { return false; }
std::unique_ptr<Collective> make_gloo_collective(const DistEnv&) {
  SW_THROW(Error, "this build has no Gloo backend (install libgloo-dev and rebuild)");
}
#endif

}  // namespace sw
