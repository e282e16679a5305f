#include "data/table_version.h"

#include <algorithm>
#include <filesystem>

#include "core/error.h"
#include "core/strings.h"

namespace sw {

namespace fs = std::filesystem;

std::vector<std::string> table_versions(const std::string& dataroot) {
  std::vector<std::string> found;
  std::error_code ec;
  if (!fs::is_directory(dataroot, ec)) return found;
  for (const auto& e : fs::directory_iterator(dataroot, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("v1.0-", 0) == 0 && e.is_directory(ec)) found.push_back(name);
  }
  std::sort(found.begin(), found.end());
  return found;
}

std::string resolve_table_version(const std::string& dataroot, const std::string& version) {
  std::error_code ec;
  const bool root_exists = fs::is_directory(dataroot, ec);
  const std::vector<std::string> found = table_versions(dataroot);
  if (!version.empty()) {
    if (fs::is_directory(fs::path(dataroot) / version, ec)) return version;
    const std::string hint = closest_match(version, found);
    SW_THROW(DataError, (fs::path(dataroot) / version).string(), ": nuScenes table folder not found (data root '",
             dataroot, "' ",
             !root_exists     ? "is not a folder"
             : found.empty() ? "has no v1.0-* table folder"
                             : "has " + join(found, ", "),
             ")", hint.empty() ? std::string() : "; did you mean '" + hint + "'?");
  }
  SW_CHECK_DATA(root_exists, "data root '", dataroot, "' is not a folder");
  if (found.empty())
    SW_THROW(DataError, "data root '", dataroot, "' has no nuScenes table folder (v1.0-*/ holding scene.json, ...)");
  if (found.size() > 1)
    SW_THROW(ConfigError, "data root '", dataroot, "' has ", found.size(), " table folders (", join(found, ", "),
             "): pass --version");
  return found[0];
}

}  // namespace sw
