cmake_minimum_required(VERSION 3.18)
project(sparseworld VERSION 0.2.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SW_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SW_USE_OPENCV "Decode/resize images through OpenCV when it is found (else libjpeg-turbo only)" ON)
option(SW_USE_PCH "Precompile the LibTorch headers" ON)
set(SW_SANITIZE "" CACHE STRING "Comma-separated sanitizers for a checking build, e.g. address,undefined")
set(SW_OFFLINE_DEPS "" CACHE PATH "Prefix made by scripts/pack_offline_deps.sh (air-gapped GPU hosts)")
set(SW_PYTHON "/usr/bin/python3" CACHE FILEPATH "Python interpreter with torch + numpy for the interoperability tests")

set(SW_CUDA_ARCHITECTURES "90" CACHE STRING
    "CUDA architectures of the kernels (90 = H100/H200; a list such as \"80;90\"); -DCMAKE_CUDA_ARCHITECTURES wins")
if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)  # before enable_language(CUDA), which would pick nvcc's default
  set(CMAKE_CUDA_ARCHITECTURES "${SW_CUDA_ARCHITECTURES}")
endif()
option(SW_USE_CCACHE "Compile through ccache when it is installed and no CMAKE_CXX_COMPILER_LAUNCHER is given" ON)
# Unity build: each target's C++ sources compiled in batches of SW_UNITY_BATCH (one translation unit per batch), so
# the LibTorch templates a batch shares are instantiated and optimised once; a clean build takes less time, an edited
# file recompiles with its batch (docs/development.md, "Layout and build time"). Sources with their own compile properties and
# CUDA sources are compiled alone.
option(SW_UNITY_BUILD "Compile each target's sources in batches (CMake unity build)" ON)
set(SW_UNITY_BATCH 8 CACHE STRING "Sources per unity batch (SW_UNITY_BUILD)")
if(SW_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
  set(CMAKE_UNITY_BUILD_BATCH_SIZE ${SW_UNITY_BATCH})
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(SwDependencies)

# ---- one static library per area (src/<area>), acyclic dependencies (docs/architecture.md) -----------
# core <- io <- data;  io <- synth;  core <- ops <- models;  ops <- losses;  data, ops <- eval;
# data, eval, models <- config (the aggregate Config);  models, eval, io, config <- deploy;
# eval, losses, models, data, synth, io, config <- train <- bench;  eval, data <- viz
# (scripts/check_layers.py checks that the includes of every file follow these edges)
set(SW_AREA_DEPS_core "")
set(SW_AREA_DEPS_io "sw_core")
set(SW_AREA_DEPS_data "sw_io")
set(SW_AREA_DEPS_synth "sw_io")
set(SW_AREA_DEPS_ops "sw_core")
set(SW_AREA_DEPS_models "sw_ops")
set(SW_AREA_DEPS_losses "sw_ops")
set(SW_AREA_DEPS_eval "sw_data;sw_ops")
set(SW_AREA_DEPS_config "sw_data;sw_eval;sw_models;sw_losses")
set(SW_AREA_DEPS_deploy "sw_models;sw_eval;sw_io;sw_config")
set(SW_AREA_DEPS_train "sw_eval;sw_losses;sw_models;sw_data;sw_synth;sw_io;sw_config")
set(SW_AREA_DEPS_bench "sw_train")
set(SW_AREA_DEPS_viz "sw_eval;sw_data")
set(SW_AREAS core io data synth ops models losses eval config deploy train bench viz)

foreach(area IN LISTS SW_AREAS)
  file(GLOB _srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/${area}/*.cpp")
  if(SW_WITH_CUDA)
    file(GLOB _cu CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/${area}/*.cu")
    set_source_files_properties(${_cu} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
    list(APPEND _srcs ${_cu})
  endif()
  if(_srcs)
    add_library(sw_${area} STATIC ${_srcs})
    target_link_libraries(sw_${area} PUBLIC sw_deps ${SW_AREA_DEPS_${area}})
    if(SW_USE_PCH)
      if(area STREQUAL "core")
        target_precompile_headers(sw_core PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/src/core/pch.h")
      else()
        target_precompile_headers(sw_${area} REUSE_FROM sw_core)
      endif()
    endif()
    sw_apply_warnings(sw_${area})
  else()
    add_library(sw_${area} INTERFACE)
    target_link_libraries(sw_${area} INTERFACE sw_deps ${SW_AREA_DEPS_${area}})
  endif()
endforeach()
target_link_libraries(sw_core PUBLIC ${CMAKE_DL_LIBS})  # dladdr: which BLAS serves sgemm_ (src/core/blas.h)
target_include_directories(sw_core PUBLIC "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>"
                           "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/sparseworld>")
# the version reaches one translation unit only (src/core/version.h), so a bump does not rebuild the project
set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/src/core/version.cpp" PROPERTIES
                            COMPILE_DEFINITIONS SW_VERSION="${PROJECT_VERSION}" SKIP_UNITY_BUILD_INCLUSION ON)
# the official split lists are compiled in: nothing reads the source tree at run time
include(SwOfficialSplits)
sw_generate_official_splits(_sw_splits_cpp)
target_sources(sw_data PRIVATE "${_sw_splits_cpp}")
if(SW_WITH_CUDA)
  target_compile_definitions(sw_core PUBLIC SW_WITH_CUDA=1)
endif()
if(SW_HAVE_OPENCV)
  target_compile_definitions(sw_core PUBLIC SW_HAVE_OPENCV=1)
endif()
if(SW_HAVE_TORCH_PROFILER)
  # only the one translation unit that includes the profiler headers (outside the precompiled header)
  set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/src/bench/op_profile.cpp" PROPERTIES
                              COMPILE_DEFINITIONS SW_HAVE_TORCH_PROFILER=1 SKIP_PRECOMPILE_HEADERS ON
                              SKIP_UNITY_BUILD_INCLUSION ON)
endif()
# sources that define macros ahead of their includes (the c10d backends) are compiled alone in a unity build
set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/src/train/distributed_gloo.cpp"
                            "${CMAKE_CURRENT_SOURCE_DIR}/src/train/distributed_nccl.cpp"
                            PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
add_library(sparseworld_core INTERFACE)
foreach(area IN LISTS SW_AREAS)
  target_link_libraries(sparseworld_core INTERFACE sw_${area})
endforeach()

# ---- CUDA kernels compile everywhere nvcc exists (CI has it, even with a CPU-only LibTorch) ---------
if(NOT SW_WITH_CUDA)
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    enable_language(CUDA)
    set(CMAKE_CUDA_STANDARD 17)
    file(GLOB _cu_check CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/ops/*.cu")
    if(_cu_check)
      add_library(sw_cuda_compile_check OBJECT ${_cu_check})
      set_target_properties(sw_cuda_compile_check PROPERTIES UNITY_BUILD OFF)
      target_include_directories(sw_cuda_compile_check PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/src")
      message(STATUS "SparseWorld: CPU LibTorch; CUDA kernels are compiled (not linked) with ${CMAKE_CUDA_COMPILER}")
    endif()
  else()
    message(STATUS "SparseWorld: no nvcc; CUDA kernels not compiled")
  endif()
endif()

# ---- the program ----------------------------------------------------------------------------
file(GLOB SW_CLI_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/cli/*.cpp")
add_executable(sparseworld ${SW_CLI_SOURCES})
target_link_libraries(sparseworld PRIVATE sparseworld_core)
if(SW_USE_PCH)
  target_precompile_headers(sparseworld REUSE_FROM sw_core)
endif()
sw_apply_warnings(sparseworld)

# ---- install: the program, the area libraries, their headers and a CMake package --------------------
# cmake --install build --prefix P, then find_package(SparseWorld) with CMAKE_PREFIX_PATH=P (examples/cpp;
# docs/development.md, "Installing")
include(CMakePackageConfigHelpers)
set(SW_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/SparseWorld")
install(TARGETS sparseworld RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
set(_sw_lib_targets sw_deps sw_headeronly)
foreach(area IN LISTS SW_AREAS)
  list(APPEND _sw_lib_targets sw_${area})
endforeach()
install(TARGETS ${_sw_lib_targets} EXPORT SparseWorldTargets ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/src/" DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/sparseworld"
        FILES_MATCHING PATTERN "*.h" PATTERN "cli" EXCLUDE)
install(EXPORT SparseWorldTargets NAMESPACE SparseWorld:: DESTINATION "${SW_INSTALL_CMAKEDIR}")
set(SW_LINKS_CLI11_TARGET OFF)
if(TARGET CLI11::CLI11)
  set(SW_LINKS_CLI11_TARGET ON)
endif()
configure_package_config_file("${CMAKE_CURRENT_SOURCE_DIR}/cmake/SparseWorldConfig.cmake.in"
                              "${CMAKE_CURRENT_BINARY_DIR}/SparseWorldConfig.cmake" INSTALL_DESTINATION "${SW_INSTALL_CMAKEDIR}")
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/SparseWorldConfigVersion.cmake"
                                 COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/SparseWorldConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/SparseWorldConfigVersion.cmake"
              "${CMAKE_CURRENT_SOURCE_DIR}/cmake/SwOfflineTargets.cmake" DESTINATION "${SW_INSTALL_CMAKEDIR}")

# ---- tests: one binary per area, mirroring src/ ---------------------------------------------
if(SW_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
