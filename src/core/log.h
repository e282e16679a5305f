// One logger for the whole program (spdlog): console + <work_dir>/log.txt, rank 0 only in distributed
// runs (other ranks print warnings and errors only). Scalars use stable names, e.g. train/loss/pts_l3.
#pragma once
#include <spdlog/spdlog.h>

#include <string>

namespace sw::log {

/// level: trace, debug, info, warn, error, off. Throws ConfigError on an unknown level.
void init(const std::string& level = "info", int rank = 0);

/// Also write every line to `path` (created with its folder; appended).
void add_file(const std::string& path);

int rank();

/// Route LibTorch's warnings (TORCH_WARN) raised on the calling thread to this logger: notices about LibTorch
/// itself that a user cannot act on (e.g. "scatter_reduce() is in beta") at debug level, the others as warnings.
/// main() calls it once, before the command runs.
void route_torch_warnings();

}  // namespace sw::log
