# Stand-alone build of the C++ examples:
#   run_exported: a module written by `sparseworld export`, with nothing but LibTorch
#   stream_scene: streaming inference with the installed SparseWorld package (cmake --install build --prefix P)
#   cmake -S examples/cpp -B build-example -DCMAKE_PREFIX_PATH="P;$(python3 -c 'import torch; print(torch.utils.cmake_prefix_path)')"
#   cmake --build build-example && build-example/run_exported model.pt cpu
# (docs/deploy.md; without the package only run_exported is built)
cmake_minimum_required(VERSION 3.18)
project(sparseworld_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_package(Torch REQUIRED)
add_executable(run_exported run_exported.cpp)
target_link_libraries(run_exported PRIVATE ${TORCH_LIBRARIES})

find_package(SparseWorld 0.2 CONFIG)
if(SparseWorld_FOUND)
  add_executable(stream_scene stream_scene.cpp)
  target_link_libraries(stream_scene PRIVATE SparseWorld::sw_deploy)
else()
  message(STATUS "SparseWorld package not found (CMAKE_PREFIX_PATH): stream_scene is not built")
endif()
