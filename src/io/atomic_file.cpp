#include "io/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <fstream>
#include <system_error>

#include "core/error.h"

namespace sw {
namespace fs = std::filesystem;

void fsync_path(const std::string& path, bool directory) {
  int fd = ::open(path.c_str(), directory ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

void write_text_atomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out.flush()) SW_THROW(Error, "cannot write ", tmp.string());
  }
  fsync_path(tmp.string(), false);
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) SW_THROW(Error, "cannot move ", tmp.string(), " into place at ", path.string(), ": ", ec.message());
}

}  // namespace sw
