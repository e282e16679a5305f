// Binary cache of the parsed nuScenes table index (data.cache_index). The trainval JSON tables take seconds to
// tens of seconds to parse; the cache reloads the same NuScenesTables in a fraction of that.
//
// The cache file stores a stamp of the version folder (name, size and modification time of every *.json there)
// and is used only when the stamp matches; otherwise the JSON is parsed and the cache rewritten. A cache that
// cannot be read (corrupt, other format version) is ignored with a warning; failing to write one is a warning.
#pragma once
#include <string>

#include "data/nuscenes_tables.h"

namespace sw {

/// Default cache location: <dataroot>/<version>/sw_index.bin.
std::string default_index_cache_path(const std::string& dataroot, const std::string& version);

/// Load the tables through the cache at `cache_path` ("" = default). `use_cache` = false parses the JSON only.
/// `*from_cache` (optional) tells whether the cache was used.
NuScenesTables load_tables_cached(const std::string& dataroot, const std::string& version, bool use_cache,
                                  const std::string& cache_path = "", bool* from_cache = nullptr);

/// Serialise / deserialise (exposed for tests). read throws DataError on a malformed file.
void write_index_cache(const NuScenesTables& t, const std::string& path, const std::string& stamp);
bool read_index_cache(const std::string& path, const std::string& stamp, NuScenesTables& out);

/// Stamp of the version folder: sorted "name:size:mtime;" of the *.json files.
std::string tables_stamp(const std::string& dataroot, const std::string& version);

}  // namespace sw
