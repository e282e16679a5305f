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

fs::path temporary_sibling(const fs::path& target) { return target.string() + ".tmp." + std::to_string(::getpid()); }

void move_into_place(const fs::path& tmp, const fs::path& target, const std::string& what) {
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    const std::string why = ec.message();
    fs::remove(tmp, ec);
    SW_THROW(Error, "cannot move ", what, " ", tmp.string(), " into place at ", target.string(), ": ", why);
  }
  fsync_path(target.has_parent_path() ? target.parent_path().string() : ".", true);
}

void write_text_atomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = temporary_sibling(path);
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out.flush()) {
      out.close();
      std::error_code ec;
      fs::remove(tmp, ec);
      SW_THROW(Error, "cannot write ", tmp.string());
    }
  }
  fsync_path(tmp.string(), false);
  move_into_place(tmp, path, "the new text of");
}

}  // namespace sw
