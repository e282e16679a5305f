// The --device words of every command (cpu, cuda, auto) as a torch::Device.
#pragma once
#include <string>

#include <c10/core/Device.h>

namespace sw {

/// "cpu", "cuda" (device `index`; ConfigError when CUDA is not available) or "auto" (CUDA device `index` when
/// available, else the CPU). Anything else is a ConfigError naming the word.
c10::Device parse_device(const std::string& name, int index = 0);

}  // namespace sw
