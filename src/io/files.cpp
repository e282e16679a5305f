#include "io/files.h"

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "io/json.h"

namespace sw {

std::string read_file_bytes(const std::string& path) { return json::read_text_file(path); }

void write_file_bytes(const std::string& path, const std::string& bytes) {
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  std::ofstream f(path, std::ios::binary);
  SW_CHECK_DATA(f.good(), "cannot write '", path, "'");
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  SW_CHECK_DATA(f.good(), "error writing '", path, "'");
}

}  // namespace sw
