// Replacing a small text file (config.yaml, best.json) so that a reader sees the old text or the new one, never a
// part: written to a temporary sibling, synced, renamed into place.
#pragma once
#include <filesystem>
#include <string>

namespace sw {

/// fsync(2) a file or (directory = true) a folder, so that a rename into it survives a crash; errors are ignored.
void fsync_path(const std::string& path, bool directory);

/// <target>.tmp.<pid>: the sibling a new version of `target` is written to before move_into_place().
std::filesystem::path temporary_sibling(const std::filesystem::path& target);

/// Rename `tmp` onto `target` (atomic on POSIX: a reader sees the old file or the new one), then fsync the folder
/// so that the rename survives a crash. On failure removes `tmp` and throws sw::Error naming `what`, `tmp` and
/// `target`; `target` stays as it was. The one way every file of a run is replaced (checkpoints, latest.pt,
/// config.yaml, best.json).
void move_into_place(const std::filesystem::path& tmp, const std::filesystem::path& target, const std::string& what);

/// `text` into a temporary sibling, fsync, move_into_place. Throws sw::Error naming the file when it cannot be
/// written or moved into place; the old file stays intact and no temporary is left behind.
void write_text_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace sw
