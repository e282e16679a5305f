// The program's version: `project(sparseworld VERSION ...)` in CMakeLists.txt, compiled into one translation unit
// (src/core/version.cpp) so that a version bump rebuilds one file.
#pragma once

namespace sw {

/// "0.2.0": the version of this build.
const char* version();

}  // namespace sw
