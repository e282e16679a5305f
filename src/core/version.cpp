#include "core/version.h"

#ifndef SW_VERSION
#error "SW_VERSION is set by CMakeLists.txt for this file only"
#endif

namespace sw {

const char* version() { return SW_VERSION; }

}  // namespace sw
