# Finds every dependency once and exposes them through the interface target `sw_deps`.
# CPU hosts: Debian packages. Air-gapped CUDA hosts: SW_OFFLINE_DEPS (scripts/pack_offline_deps.sh)
# plus the LibTorch of the PyTorch wheel (CMAKE_PREFIX_PATH from torch.utils.cmake_prefix_path).

if(SW_OFFLINE_DEPS)
  list(PREPEND CMAKE_PREFIX_PATH "${SW_OFFLINE_DEPS}")
  set(ENV{PKG_CONFIG_PATH} "${SW_OFFLINE_DEPS}/lib/pkgconfig:$ENV{PKG_CONFIG_PATH}")
endif()

find_package(Torch REQUIRED)
find_package(Threads REQUIRED)

if(SW_OFFLINE_DEPS)
  # Air-gapped host: everything but LibTorch/CUDA comes from the packed prefix (headers + static libs).
  set(_d "${SW_OFFLINE_DEPS}")
  if(NOT EXISTS "${_d}/include_first/spdlog/spdlog.h")
    message(FATAL_ERROR "SW_OFFLINE_DEPS=${_d} lacks include_first/spdlog; re-run scripts/pack_offline_deps.sh")
  endif()
  include(SwOfflineTargets)  # yaml-cpp, JPEG::JPEG, PNG::PNG, ZLIB::ZLIB, Eigen3::Eigen, GTest::gtest
  sw_offline_targets("${_d}")
  add_library(sw_headeronly INTERFACE)
  # -I (searched before every -isystem): spdlog's fmt wins over the newer fmt inside the wheel's torch/include
  # (build tree only: the prefix may lie inside the source tree, which an installed package must not point into;
  # an installed SparseWorldConfig.cmake adds the prefix's folders itself)
  target_include_directories(sw_headeronly BEFORE INTERFACE "$<BUILD_INTERFACE:${_d}/include_first>")
  target_include_directories(sw_headeronly INTERFACE "$<BUILD_INTERFACE:${_d}/include>")
  # spdlog and fmt as header-only libraries (no ABI coupling with the wheel's bundled fmt)
  target_compile_definitions(sw_headeronly INTERFACE SPDLOG_HEADER_ONLY SPDLOG_FMT_EXTERNAL FMT_HEADER_ONLY)
else()
  find_package(ZLIB REQUIRED)
  find_package(JPEG REQUIRED)
  find_package(PNG REQUIRED)
  find_package(yaml-cpp REQUIRED)
  find_package(Eigen3 REQUIRED NO_MODULE)
  find_package(fmt REQUIRED)
  find_package(spdlog REQUIRED)
  find_package(CLI11 QUIET)
  add_library(sw_headeronly INTERFACE)
  if(TARGET CLI11::CLI11)
    target_link_libraries(sw_headeronly INTERFACE CLI11::CLI11)
  else()
    find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
    target_include_directories(sw_headeronly INTERFACE "${CLI11_INCLUDE_DIR}")
  endif()
  target_link_libraries(sw_headeronly INTERFACE spdlog::spdlog fmt::fmt)
endif()

set(SW_HAVE_OPENCV OFF)
if(SW_USE_OPENCV)
  find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs)
  if(OpenCV_FOUND)
    set(SW_HAVE_OPENCV ON)
  endif()
endif()

# CUDA sources are compiled only when the LibTorch found was built with CUDA.
set(SW_WITH_CUDA OFF)
if(TORCH_CUDA_LIBRARIES OR CUDA_FOUND OR TARGET torch_cuda OR TARGET c10_cuda)
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    enable_language(CUDA)
    set(CMAKE_CUDA_STANDARD 17)
    set(SW_WITH_CUDA ON)
  endif()
endif()

add_library(sw_deps INTERFACE)
# libstdc++ is linked (and so searched) before LibTorch: the PyTorch wheel's libtorch.so exports some libstdc++
# symbols of its own (e.g. std::filesystem::remove_all), and when it comes first in the search order our calls
# bind to its copy, which jumped to address 0 on the GPU machine (docs/gpu.md). Harmless elsewhere.
target_link_libraries(sw_deps INTERFACE "-Wl,--push-state,--no-as-needed" stdc++ "-Wl,--pop-state"
                      ${TORCH_LIBRARIES} Threads::Threads ZLIB::ZLIB JPEG::JPEG PNG::PNG yaml-cpp Eigen3::Eigen sw_headeronly)
set(SW_EXTRA_INCLUDE_DIRS "" CACHE STRING "Extra include folders (e.g. the nccl.h of the NCCL wheel)")
if(SW_EXTRA_INCLUDE_DIRS)
  target_include_directories(sw_deps INTERFACE ${SW_EXTRA_INCLUDE_DIRS})
endif()
if(SW_HAVE_OPENCV)
  target_link_libraries(sw_deps INTERFACE ${OpenCV_LIBS})
  target_include_directories(sw_deps INTERFACE ${OpenCV_INCLUDE_DIRS})
endif()
# the Python-free parts of c10d (ProcessGroupGloo/NCCL, TCPStore) live in libtorch itself
# TORCH_CXX_FLAGS (the C++ ABI flag) travels with the torch target itself.

if(SW_SANITIZE)
  string(REPLACE "," ";" _san "${SW_SANITIZE}")
  foreach(s IN LISTS _san)
    target_compile_options(sw_deps INTERFACE -fsanitize=${s} -fno-omit-frame-pointer)
    target_link_options(sw_deps INTERFACE -fsanitize=${s})
  endforeach()
endif()

# LibTorch's own profiler (src/bench/op_profile.cpp, `bench --profile`): its C++ API is internal, so check at
# configure time that the calls the module makes compile against this LibTorch; without it the module reports
# that it is not compiled in instead of breaking the build.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_INCLUDES ${TORCH_INCLUDE_DIRS} ${PROJECT_SOURCE_DIR}/src)
set(CMAKE_REQUIRED_FLAGS "-std=c++17 ${TORCH_CXX_FLAGS}")
set(_sw_try_type "${CMAKE_TRY_COMPILE_TARGET_TYPE}")
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
check_cxx_source_compiles([=[
#include <set>
#include <torch/csrc/autograd/profiler_kineto.h>
#include "core/torch_compat.h"
namespace prof = torch::autograd::profiler;
int probe() {
  std::set<prof::ActivityType> a{prof::ActivityType::CPU, prof::ActivityType::CUDA};
  const prof::ProfilerConfig c(prof::ProfilerState::KINETO, false, false, false, false, false);
  prof::prepareProfiler(c, a);
  prof::enableProfiler(c, a);
  std::unique_ptr<prof::ProfilerResult> r = prof::disableProfiler();
  double us = 0;
  for (const auto& e : r->events())
    us += sw::compat::profiler_event_us(e) + (e.deviceType() == c10::DeviceType::CPU) + e.name().size();
  r->save("trace.json");
  return static_cast<int>(us);
}
]=] SW_HAVE_TORCH_PROFILER_V2)  # _V2: a build folder whose cached probe used durationUs() re-probes
set(SW_HAVE_TORCH_PROFILER ${SW_HAVE_TORCH_PROFILER_V2})
set(CMAKE_TRY_COMPILE_TARGET_TYPE "${_sw_try_type}")
unset(CMAKE_REQUIRED_INCLUDES)
unset(CMAKE_REQUIRED_FLAGS)

if(SW_USE_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(CCACHE_PROGRAM ccache)
  if(CCACHE_PROGRAM)
    # without this sloppiness ccache counts every compile that includes the precompiled header as uncacheable and
    # caches nothing (docs/development.md, "Layout and build time")
    set(CMAKE_CXX_COMPILER_LAUNCHER "${CMAKE_COMMAND}" -E env
        "CCACHE_SLOPPINESS=pch_defines,time_macros" "${CCACHE_PROGRAM}")
  endif()
endif()

function(sw_apply_warnings target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wno-unused-parameter>)
endfunction()

message(STATUS "SparseWorld: LibTorch ${Torch_VERSION}, CUDA sources ${SW_WITH_CUDA}, OpenCV ${SW_HAVE_OPENCV}, "
               "profiler API ${SW_HAVE_TORCH_PROFILER}")
