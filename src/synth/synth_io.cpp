#include "synth/synth_io.h"

#include "core/error.h"
#include "io/jpeg.h"
#include "io/npz.h"

namespace sw::synth {

std::string npy_bytes(const std::vector<int64_t>& shape, const std::vector<uint8_t>& data) {
  return serialize_npy(uint8_array(shape, data));
}

std::string npz_bytes(const std::vector<NpyMember>& members) {
  std::vector<std::pair<std::string, NpyArray>> arrays;
  for (const NpyMember& m : members) {
    SW_CHECK(m.data || m.data_u16, "synth: npz member ", m.name, " has no data");
    arrays.emplace_back(m.name, m.data ? uint8_array(m.shape, *m.data) : uint16_array(m.shape, *m.data_u16));
  }
  return sw::npz_bytes(arrays);
}

std::string jpeg_bytes(const std::vector<uint8_t>& rgb, int width, int height, int quality) {
  SW_CHECK(rgb.size() == size_t(width) * height * 3, "synth: jpeg buffer size mismatch");
  JpegEncodeOptions o;
  o.quality = quality;
  return encode_jpeg(rgb.data(), width, height, o);
}

}  // namespace sw::synth
