// The intra-op thread count of LibTorch's CPU kernels (docs/performance.md, "CPU threads").
//
// LibTorch starts with one thread per physical core as its CPU-info library counts them; on some virtual
// machines that count is 1 although the kernel reports 2 cores of one thread each (the 2-vCPU development and CI
// VMs: lscpu "Core(s) per socket: 2", LibTorch 1.13 at::get_num_threads() 1), which leaves half the machine idle.
// The program and the test binaries therefore count the physical cores themselves: the distinct (package, core)
// pairs of the CPUs this process may run on (/sys/devices/system/cpu/cpuN/topology). OMP_NUM_THREADS, when set,
// wins, as it does for LibTorch itself.
#pragma once

namespace sw {

/// Physical cores among the CPUs this process may run on (sched_getaffinity + sysfs topology); 0 when unknown.
int physical_cores_available();

/// Unless OMP_NUM_THREADS is set: raises LibTorch's intra-op threads to physical_cores_available() when that is
/// more (never lowers them). Call once at start, before the first parallel op. Returns the thread count in effect.
int configure_intra_op_threads();

}  // namespace sw
