// Replacing a small text file (config.yaml, best.json) so that a reader sees the old text or the new one, never a
// part: written to a temporary sibling, synced, renamed into place.
#pragma once
#include <filesystem>
#include <string>

namespace sw {

/// fsync(2) a file or (directory = true) a folder, so that a rename into it survives a crash; errors are ignored.
void fsync_path(const std::string& path, bool directory);

/// Throws sw::Error naming the file when it cannot be written or moved into place; the old file stays intact.
void write_text_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace sw
