// TensorBoard event files written directly: TFRecord framing (u64 length, masked CRC32C of the length,
// payload, masked CRC32C of the payload) around hand-encoded tensorflow.Event / Summary protobufs, so that
// `tensorboard --logdir <work_dir>` reads them without any TensorFlow or protobuf library here.
#pragma once
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace sw {

/// CRC-32C (Castagnoli), as TFRecord uses it.
uint32_t crc32c(const void* data, size_t n);
/// TFRecord's masked CRC: ((crc >> 15) | (crc << 17)) + 0xa282ead8.
uint32_t masked_crc32c(const void* data, size_t n);

class TensorBoardWriter {
 public:
  /// Creates <dir>/events.out.tfevents.<unix time>.<host>.sparseworld and writes the file_version event.
  explicit TensorBoardWriter(const std::string& dir);
  void add_scalar(const std::string& tag, double value, int64_t step, double wall_time = -1);
  void flush();
  const std::string& path() const { return path_; }

 private:
  void write_record(const std::string& payload);
  std::string path_;
  std::ofstream out_;
};

/// One scalar event read back from an event file (for tests and tools).
struct ScalarEvent {
  std::string tag;
  float value;
  int64_t step;
};
/// Parses an event file, checking every CRC; throws sw::DataError naming the file on corruption.
std::vector<ScalarEvent> read_scalar_events(const std::string& path);

}  // namespace sw
