// The synthetic world's file writers, on the formats of io/: .npy / .npz members that point at the generator's
// buffers (io/npz.h), JPEG camera images (io/jpeg.h).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace sw::synth {

/// One array member of an .npz archive (stored as "<name>.npy", npy format v1.0, C order): uint8 ('|u1') from
/// `data`, or little-endian uint16 ('<u2') from `data_u16` when `data` is null.
struct NpyMember {
  std::string name;
  std::vector<int64_t> shape;
  const std::vector<uint8_t>* data = nullptr;
  const std::vector<uint16_t>* data_u16 = nullptr;
};

/// The bytes of a .npy v1.0 file of a uint8 C-order array (header padded to a multiple of 64 bytes, as numpy does);
/// throws sw::Error when the data size is not the product of the shape.
std::string npy_bytes(const std::vector<int64_t>& shape, const std::vector<uint8_t>& data);

/// The bytes of an .npz of the members (io/npz.h npz_bytes: DEFLATE, numpy.savez_compressed's layout).
std::string npz_bytes(const std::vector<NpyMember>& members);

/// Baseline JPEG of an RGB image (row-major, 3 bytes a pixel), 4:2:0 chroma subsampling (io/jpeg.h).
std::string jpeg_bytes(const std::vector<uint8_t>& rgb, int width, int height, int quality);

}  // namespace sw::synth
