// libFuzzer target: the .npy parser and the ZIP/.npz reader (src/io/npz.cpp) on arbitrary bytes.
// Every input must either parse or throw sw::DataError; crashes, sanitizer reports, hangs and huge
// allocations are findings. Build: cmake -DSW_FUZZ=ON with clang (docs/development.md, "Fuzzing").
//
// Each input is used twice: as .npy bytes (parse_npy) and as an .npz file (written to a per-process file
// under /dev/shm, then listed and every member read, and read as Occ3D labels).
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "core/error.h"
#include "io/npz.h"

namespace {

std::string scratch_path() {
  const char* dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  return std::string(dir) + "/sw_fuzz_npz_" + std::to_string(getpid()) + ".npz";
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    sw::NpyArray a = sw::parse_npy(bytes, "fuzz.npy");
    // a parsed array must be self-consistent
    if (a.data.size() != static_cast<size_t>(a.numel()) * a.item_size) __builtin_trap();
  } catch (const sw::DataError&) {
  }
  static const std::string path = scratch_path();
  {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    std::fwrite(data, 1, size, f);
    std::fclose(f);
  }
  try {
    for (const std::string& m : sw::list_zip_members(path)) {
      try {
        sw::read_zip_member(path, m);
        sw::read_npy_member(path, m);
      } catch (const sw::DataError&) {
      }
    }
  } catch (const sw::DataError&) {
  }
  try {
    sw::read_occ3d_labels(path);
  } catch (const sw::DataError&) {
  }
  return 0;
}
