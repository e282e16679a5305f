// The Collective interface over any c10d process group type (ProcessGroupGloo, ProcessGroupNCCL); included
// only by the backend translation units, after their backend header.
#pragma once
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <functional>
#include <string>

#include "train/distributed.h"

namespace sw {

/// TCPStore rendezvous of torchrun's environment (rank 0 hosts the store).
inline c10::intrusive_ptr<c10d::Store> make_tcp_store(const DistEnv& env) {
  c10d::TCPStoreOptions so;
  so.port = static_cast<uint16_t>(env.master_port);
  so.isServer = env.rank == 0;
  so.numWorkers = env.world_size;
  so.waitWorkers = true;
  so.timeout = std::chrono::seconds(120);
  return c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
}

template <class PG>
class C10dCollective : public Collective {
 public:
  C10dCollective(const DistEnv& env, std::string backend, c10::intrusive_ptr<PG> pg)
      : rank_(env.rank), size_(env.world_size), backend_(std::move(backend)), pg_(std::move(pg)) {}
  int rank() const override { return rank_; }
  int world_size() const override { return size_; }
  std::string backend() const override { return backend_; }
  void allreduce_sum(std::vector<torch::Tensor>& tensors) override { pg_->allreduce(tensors)->wait(); }
  void broadcast(std::vector<torch::Tensor>& tensors, int root) override {
    c10d::BroadcastOptions o;
    o.rootRank = root;
    pg_->broadcast(tensors, o)->wait();
  }
  void barrier() override { pg_->barrier()->wait(); }

 private:
  int rank_, size_;
  std::string backend_;
  c10::intrusive_ptr<PG> pg_;
};

}  // namespace sw
