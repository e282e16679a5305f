# One GoogleTest binary per area, mirroring src/. Tests that need ../shared/realdata or Python PyTorch
# skip with a message when those are absent.
if(NOT TARGET GTest::gtest)
  find_package(GTest REQUIRED)
endif()
include(SwTestSuites)
# Compute threads per test process: ctest -j N already runs N entries side by side, and OpenMP threads of two
# processes competing for the same cores spin at each other's barriers (install_check took 311 s beside
# docs_commands with 2 threads each against 215 s with 1; docs/performance.md, "CPU threads"). 0: the program's own
# choice (one thread per physical core).
set(SW_TEST_THREADS 1 CACHE STRING "OMP_NUM_THREADS of every test entry (0 = leave unset)")
set(_sw_test_env "")
if(SW_TEST_THREADS GREATER 0)
  set(_sw_test_env "OMP_NUM_THREADS=${SW_TEST_THREADS}")
endif()
# suites that take about a minute or more on 2 cores (ctest -j2, 2026-12-20): label "slow" (ctest -LE slow runs
# the rest)
set(SW_SLOW_SUITES Trainer Cli ModelBench)
# what a test area needs beyond its own library: the deployment tests make their scenes with the generator
set(SW_TEST_EXTRA_LIBS_deploy sw_synth)

# test_examples.cpp compiles an example program inside it (its main() macro'd out): alone in a unity build
set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/deploy/test_examples.cpp" PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

file(GLOB _areas LIST_DIRECTORIES true RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(area IN LISTS _areas)
  if(NOT IS_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/${area}" OR area STREQUAL "python" OR area STREQUAL "fuzz"
     OR area STREQUAL "layers" OR area STREQUAL "bench_formats")
    continue()
  endif()
  file(GLOB _srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${area}/*.cpp")
  if(NOT _srcs)
    continue()
  endif()
  set(t test_${area})
  add_executable(${t} ${_srcs} "${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp")
  # a test binary links only its own area (and what that area depends on)
  if(TARGET sw_${area})
    target_link_libraries(${t} PRIVATE sw_${area} ${SW_TEST_EXTRA_LIBS_${area}} GTest::gtest)
  else()
    target_link_libraries(${t} PRIVATE sparseworld_core GTest::gtest)
  endif()
  target_include_directories(${t} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  set_target_properties(${t} PROPERTIES ENABLE_EXPORTS ON)  # -rdynamic: names in crash backtraces
  target_compile_definitions(${t} PRIVATE
    SW_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    SW_TEST_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
    SW_BINARY_DIR="${CMAKE_BINARY_DIR}"
    SW_PYTHON="${SW_PYTHON}")
  if(SW_USE_PCH)
    target_precompile_headers(${t} REUSE_FROM sw_core)
  endif()
  # one CTest entry per test suite, "test_<area>:<Suite>" (cmake/SwTestSuites.cmake)
  sw_add_gtest_suites(${t} TIMEOUT 900 SLOW ${SW_SLOW_SUITES} ENVIRONMENT "SW_BIN=$<TARGET_FILE:sparseworld>" ${_sw_test_env})
endforeach()

# The documentation check (scripts/check_docs.py: links, no history narrative, no citations of the external
# specifications, documented commands and options exist) and its own test on planted repositories.
add_test(NAME docs_check COMMAND "${SW_PYTHON}" "${CMAKE_SOURCE_DIR}/scripts/check_docs.py" --root "${CMAKE_SOURCE_DIR}"
         --bin $<TARGET_FILE:sparseworld>)
add_test(NAME docs_check_selftest COMMAND "${SW_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/docs/test_check_docs.py")
# The layering (every include follows the area graph of CMakeLists.txt) and the function-size limit
# (scripts/check_layers.py; docs/architecture.md), and the checker's own test on planted trees.
add_test(NAME layers_check COMMAND "${SW_PYTHON}" "${CMAKE_SOURCE_DIR}/scripts/check_layers.py" --root "${CMAKE_SOURCE_DIR}")
add_test(NAME layers_check_selftest COMMAND "${SW_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/layers/test_check_layers.py")
# The installed package: cmake --install, examples/cpp built against the prefix, its stream_scene against
# `sparseworld infer` (tests/install/check_install.sh; docs/development.md, "Installing").
add_test(NAME install_check COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/install/check_install.sh" "${CMAKE_BINARY_DIR}"
         "${CMAKE_SOURCE_DIR}" "${SW_PYTHON}")
set_tests_properties(install_check PROPERTIES TIMEOUT 900 LABELS slow COST 200 ENVIRONMENT "${_sw_test_env}")  # COST: cmake/SwTestSuitesScan.cmake
# The documented commands, run against a small synthetic world (scripts/doc_commands.py; docs/development.md,
# "The docs check"); the real-data blocks run when ../shared/realdata is there.
add_test(NAME docs_commands COMMAND "${SW_PYTHON}" "${CMAKE_SOURCE_DIR}/scripts/doc_commands.py"
         --root "${CMAKE_SOURCE_DIR}" --bin $<TARGET_FILE:sparseworld> --shared "${CMAKE_SOURCE_DIR}/../shared")
set_tests_properties(docs_commands PROPERTIES TIMEOUT 1200 LABELS slow COST 400 ENVIRONMENT "${_sw_test_env}")

# Our file formats side by side with libraries (tests/bench_formats; benchmarks, not tests; docs/architecture.md,
# "File formats: ours or a library"): the JSON reader against nlohmann-json and simdjson (built when both are
# installed: Debian nlohmann-json3-dev libsimdjson-dev). The project itself needs neither.
find_package(nlohmann_json 3 QUIET)
find_package(simdjson QUIET)
if(nlohmann_json_FOUND AND simdjson_FOUND)
  add_executable(bench_json "${CMAKE_CURRENT_SOURCE_DIR}/bench_formats/bench_json.cpp")
  target_link_libraries(bench_json PRIVATE sw_io nlohmann_json::nlohmann_json simdjson::simdjson)
endif()

# ---- libFuzzer targets (opt-in): the .npy/.npz reader and the JSON/table reader, built from their sources with
# clang's -fsanitize=fuzzer,address,undefined and without LibTorch. Configure a separate build directory with
#   cmake -S . -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++-14 -DSW_FUZZ=ON && ninja -C build-fuzz fuzz_npz fuzz_tables
# (docs/development.md, "Fuzzing").
option(SW_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)
if(SW_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SW_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++-14), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  set(_fuzz_src_npz "${CMAKE_SOURCE_DIR}/src/io/npz.cpp")
  set(_fuzz_src_tables "${CMAKE_SOURCE_DIR}/src/io/json.cpp" "${CMAKE_SOURCE_DIR}/src/data/nuscenes_tables.cpp"
      "${CMAKE_SOURCE_DIR}/src/core/strings.cpp")
  foreach(f npz tables)
    add_executable(fuzz_${f} "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_${f}.cpp" ${_fuzz_src_${f}})
    target_include_directories(fuzz_${f} PRIVATE "${CMAKE_SOURCE_DIR}/src")
    target_compile_options(fuzz_${f} PRIVATE -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined)
    target_link_options(fuzz_${f} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(fuzz_${f} PRIVATE ZLIB::ZLIB Eigen3::Eigen sw_headeronly Threads::Threads)
  endforeach()
endif()
