#include "io/files.h"

#include <filesystem>
#include <fstream>
#include <iterator>

#include "core/error.h"

namespace sw {

std::string read_file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  SW_CHECK_DATA(f.good(), "cannot read '", path, "'");
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void write_file_bytes(const std::string& path, const std::string& bytes) {
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  std::ofstream f(path, std::ios::binary);
  SW_CHECK_DATA(f.good(), "cannot write '", path, "'");
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  SW_CHECK_DATA(f.good(), "error writing '", path, "'");
}

}  // namespace sw
