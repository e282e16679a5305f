// Starting N copies of a program with torchrun's environment (single host); used by `sparseworld launch`
// and by the multi-process tests.
#pragma once
#include <map>
#include <string>
#include <vector>

namespace sw {

/// A free TCP port on 127.0.0.1 (bound and released; tiny race window, fine for one host).
int free_tcp_port();

/// Run `argv` `nproc` times with RANK, LOCAL_RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT set (plus `extra_env`).
/// Waits for all; if one fails, the others are terminated. Returns the first non-zero exit code, or 0.
int launch_processes(const std::vector<std::string>& argv, int nproc, int master_port,
                     const std::map<std::string, std::string>& extra_env = {});

/// Path of the running executable.
std::string self_executable();

}  // namespace sw
