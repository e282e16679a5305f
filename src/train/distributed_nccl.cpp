// ProcessGroupNCCL behind the Collective interface (compiled in for CUDA builds that find nccl.h).
#include "train/distributed.h"

#if defined(SW_WITH_CUDA) && __has_include(<nccl.h>)
#define USE_C10D_NCCL 1
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#include "train/c10d_collective.h"
#define SW_HAVE_NCCL 1
#endif

#include "core/error.h"

namespace sw {

#ifdef SW_HAVE_NCCL

bool have_nccl() { return true; }
std::unique_ptr<Collective> make_nccl_collective(const DistEnv& env, int device) {
  (void)device;  // the caller has made `device` current; NCCL binds communicators lazily to it
  auto pg = c10::make_intrusive<c10d::ProcessGroupNCCL>(make_tcp_store(env), env.rank, env.world_size,
                                                        c10d::ProcessGroupNCCL::Options::create());
  return std::make_unique<C10dCollective<c10d::ProcessGroupNCCL>>(env, "nccl", pg);
}
#else
bool have_nccl() { return false; }
std::unique_ptr<Collective> make_nccl_collective(const DistEnv&, int) {
  SW_THROW(Error, "this build has no NCCL backend (needs a CUDA LibTorch and nccl.h)");
}
#endif

}  // namespace sw
