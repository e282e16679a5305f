// Whole files as bytes: every area's one way to read or write a file it does not parse in a stream.
#pragma once
#include <string>

namespace sw {

/// The file's bytes (json::read_text_file: "<path>: cannot open file" / "read failed" as sw::DataError).
std::string read_file_bytes(const std::string& path);

/// `bytes` into `path`, creating parent folders; sw::DataError naming the file on failure. Not atomic: for
/// files a crash must not leave half-written use write_text_atomically (io/atomic_file.h).
void write_file_bytes(const std::string& path, const std::string& bytes);

}  // namespace sw
