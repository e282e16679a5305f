// File writers used by `sparseworld synth`: NumPy .npz (own ZIP writer, DEFLATE members via zlib), JPEG
// (libjpeg-turbo), PNG (zlib), and a JPEG reader for the tests and the docs picture.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace sw::synth {

/// One uint8 array member of an .npz archive (stored as "<name>.npy", npy format v1.0, descr '|u1', C order).
struct NpyMember {
  std::string name;
  std::vector<int64_t> shape;
  const std::vector<uint8_t>* data = nullptr;
};

/// The bytes of a .npy v1.0 file of a uint8 C-order array (header padded to a multiple of 64 bytes, as numpy does).
std::string npy_bytes(const std::vector<int64_t>& shape, const std::vector<uint8_t>& data);

/// The bytes of a ZIP archive (numpy.savez_compressed layout: DEFLATE, fixed 1980-01-01 timestamp, no extras).
std::string npz_bytes(const std::vector<NpyMember>& members, int level = 6);

/// Writes `bytes` to `path`, creating parent folders; throws sw::DataError on failure.
void write_bytes(const std::string& path, const std::string& bytes);

/// Baseline JPEG of an RGB image (row-major, 3 bytes a pixel), 4:2:0 chroma subsampling.
std::string jpeg_bytes(const std::vector<uint8_t>& rgb, int width, int height, int quality);
/// Decodes a JPEG file to RGB; throws sw::DataError on failure.
std::vector<uint8_t> read_jpeg(const std::string& path, int* width, int* height);

/// 8-bit RGB PNG.
std::string png_bytes(const std::vector<uint8_t>& rgb, int width, int height);

}  // namespace sw::synth
