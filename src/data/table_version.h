// Which nuScenes table folder (v1.0-trainval, v1.0-mini, v1.0-synth, ...) a command reads under its data root:
// the one named with --version, or the only one there is.
#pragma once
#include <string>
#include <vector>

namespace sw {

/// The table folders (named v1.0-*) directly under `dataroot`, sorted; empty when there are none or `dataroot`
/// is not a folder.
std::vector<std::string> table_versions(const std::string& dataroot);

/// The table folder to read under `dataroot`: `version` when it is not empty, else the only v1.0-* folder there.
/// DataError when `dataroot` is not a folder, when the named folder does not exist or when there is no v1.0-*
/// folder (each listing the folders that exist); ConfigError when there are several and none was named (listing
/// them: pass --version).
std::string resolve_table_version(const std::string& dataroot, const std::string& version);

}  // namespace sw
