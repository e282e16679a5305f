// ProcessGroupGloo behind the Collective interface (compiled in when the Gloo headers are present:
// Debian's libgloo-dev on CPU hosts).
#include "train/distributed.h"

#if __has_include(<gloo/transport/device.h>)
#define USE_C10D_GLOO 1
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include "train/c10d_collective.h"
#define SW_HAVE_GLOO 1
#endif

#include "core/error.h"

namespace sw {

#ifdef SW_HAVE_GLOO

bool have_gloo() { return true; }
std::unique_ptr<Collective> make_gloo_collective(const DistEnv& env) {
  auto opts = c10d::ProcessGroupGloo::Options::create(std::chrono::seconds(300));
  opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(env.master_addr));
  auto pg = c10::make_intrusive<c10d::ProcessGroupGloo>(make_tcp_store(env), env.rank, env.world_size, opts);
  return std::make_unique<C10dCollective<c10d::ProcessGroupGloo>>(env, "gloo", pg);
}
#else
bool have_gloo() { return false; }
std::unique_ptr<Collective> make_gloo_collective(const DistEnv&) {
  SW_THROW(Error, "this build has no Gloo backend (install libgloo-dev and rebuild)");
}
#endif

}  // namespace sw
