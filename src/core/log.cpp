#include "core/log.h"

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>

#include <filesystem>

#include "core/error.h"
#include "core/torch_compat.h"

namespace sw::log {
namespace {
int g_rank = 0;
spdlog::level::level_enum g_level = spdlog::level::info;

// LibTorch warnings about LibTorch, not about the run (matched as substrings of the message)
constexpr const char* kTorchNotices[] = {
    "scatter_reduce() is in beta",  // LibTorch 1.13, once per process: the voxelisation's amax scatter
};

void torch_warning_to_log(const char* file, uint32_t line, const std::string& msg) {
  for (const char* notice : kTorchNotices) {
    if (msg.find(notice) != std::string::npos) {
      spdlog::debug("LibTorch: {} ({}:{})", msg, file, line);
      return;
    }
  }
  spdlog::warn("LibTorch: {}", msg);
}
}  // namespace

void init(const std::string& level, int rank) {
  g_rank = rank;
  auto lvl = spdlog::level::from_str(level);
  if (lvl == spdlog::level::off && level != "off")
    SW_THROW(ConfigError, "--log-level '", level, "' is not one of {trace, debug, info, warn, error, off}");
  g_level = rank == 0 ? lvl : std::max(lvl, spdlog::level::warn);
  auto logger = spdlog::get("sw");
  if (!logger) {
    auto sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
    logger = std::make_shared<spdlog::logger>("sw", sink);
    spdlog::register_logger(logger);
  }
  logger->set_pattern(rank == 0 ? "[%Y-%m-%d %H:%M:%S.%e] [%^%l%$] %v" : "[%Y-%m-%d %H:%M:%S.%e] [%^%l%$] [rank " + std::to_string(rank) + "] %v");
  logger->set_level(g_level);
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

void add_file(const std::string& path) {
  auto logger = spdlog::default_logger();
  std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  auto sink = std::make_shared<spdlog::sinks::basic_file_sink_mt>(path, false);
  sink->set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%l] %v");
  logger->sinks().push_back(sink);
}

int rank() { return g_rank; }

void route_torch_warnings() { compat::set_torch_warning_sink(&torch_warning_to_log); }

}  // namespace sw::log
