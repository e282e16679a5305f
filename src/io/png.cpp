#include "io/png.h"

#include <zlib.h>

#include <cstdlib>
#include <cstring>

#include "core/error.h"

namespace sw {
namespace {

constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

void put_u32(std::string& s, uint32_t v) {
  for (int i = 3; i >= 0; --i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
uint32_t get_u32(const std::string& s, size_t at) {
  return (uint32_t(uint8_t(s[at])) << 24) | (uint32_t(uint8_t(s[at + 1])) << 16) | (uint32_t(uint8_t(s[at + 2])) << 8) |
         uint32_t(uint8_t(s[at + 3]));
}

void put_chunk(std::string& out, const char type[4], const std::string& data) {
  put_u32(out, static_cast<uint32_t>(data.size()));
  std::string td(type, 4);
  td += data;
  out += td;
  put_u32(out,
          static_cast<uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(td.data()), static_cast<uInt>(td.size()))));
}

int paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return a;
  return pb <= pc ? b : c;
}

/// Predictor of filter `f` for byte i of a row (bpp bytes a pixel); prev = previous raw row (or zeros).
inline int predict(int f, const uint8_t* row, const uint8_t* prev, size_t i, size_t bpp) {
  const int a = i >= bpp ? row[i - bpp] : 0, b = prev[i], c = i >= bpp ? prev[i - bpp] : 0;
  switch (f) {
    case 1:
      return a;
    case 2:
      return b;
    case 3:
      return (a + b) / 2;
    case 4:
      return paeth(a, b, c);
    default:
      return 0;
  }
}

}  // namespace

std::string encode_png(const uint8_t* rgb, int width, int height, int zlib_level) {
  SW_CHECK(width > 0 && height > 0, "cannot encode an empty ", width, "x", height, " image");
  const size_t stride = static_cast<size_t>(width) * 3;
  std::string raw;
  raw.reserve((stride + 1) * height);
  std::vector<uint8_t> zeros(stride, 0), best(stride), cand(stride);
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = rgb + y * stride;
    const uint8_t* prev = y ? row - stride : zeros.data();
    long best_cost = -1;
    int best_f = 0;
    for (int f = 0; f < 5; ++f) {
      long cost = 0;
      for (size_t i = 0; i < stride; ++i) {
        cand[i] = static_cast<uint8_t>(row[i] - predict(f, row, prev, i, 3));
        cost += cand[i] < 128 ? cand[i] : 256 - cand[i];
      }
      if (best_cost < 0 || cost < best_cost) {
        best_cost = cost;
        best_f = f;
        best.swap(cand);
      }
    }
    raw.push_back(static_cast<char>(best_f));
    raw.append(reinterpret_cast<const char*>(best.data()), stride);
  }
  uLongf zlen = compressBound(static_cast<uLong>(raw.size()));
  std::string z(zlen, '\0');
  SW_CHECK(compress2(reinterpret_cast<Bytef*>(&z[0]), &zlen, reinterpret_cast<const Bytef*>(raw.data()),
                     static_cast<uLong>(raw.size()), zlib_level) == Z_OK,
           "zlib compress2 failed");
  z.resize(zlen);
  std::string out(reinterpret_cast<const char*>(kSignature), 8);
  std::string ihdr;
  put_u32(ihdr, static_cast<uint32_t>(width));
  put_u32(ihdr, static_cast<uint32_t>(height));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // depth 8, RGB, deflate, adaptive filtering, no interlace
  put_chunk(out, "IHDR", ihdr);
  put_chunk(out, "IDAT", z);
  put_chunk(out, "IEND", "");
  return out;
}

PngImage decode_png(const std::string& bytes, const std::string& what) {
  SW_CHECK_DATA(bytes.size() >= 8 && std::memcmp(bytes.data(), kSignature, 8) == 0, what, ": not a PNG file");
  size_t at = 8;
  uint32_t w = 0, h = 0;
  int colour = -1;
  std::string idat;
  bool end = false;
  while (!end) {
    SW_CHECK_DATA(at + 12 <= bytes.size(), what, ": truncated PNG (chunk header at byte ", at, ")");
    const uint32_t len = get_u32(bytes, at);
    SW_CHECK_DATA(at + 12 + len <= bytes.size(), what, ": truncated PNG chunk at byte ", at);
    const std::string type = bytes.substr(at + 4, 4);
    const uint32_t crc = get_u32(bytes, at + 8 + len);
    SW_CHECK_DATA(crc == crc32(0, reinterpret_cast<const Bytef*>(bytes.data() + at + 4), len + 4), what,
                  ": CRC mismatch in chunk ", type);
    const std::string data = bytes.substr(at + 8, len);
    if (type == "IHDR") {
      SW_CHECK_DATA(len == 13, what, ": IHDR of ", len, " bytes");
      w = get_u32(data, 0);
      h = get_u32(data, 4);
      colour = uint8_t(data[9]);
      SW_CHECK_DATA(uint8_t(data[8]) == 8, what, ": bit depth ", int(uint8_t(data[8])), " (only 8 is read)");
      SW_CHECK_DATA(colour == 0 || colour == 2 || colour == 6, what, ": colour type ", colour, " (0, 2, 6 are read)");
      SW_CHECK_DATA(uint8_t(data[12]) == 0, what, ": interlaced PNG is not read");
    } else if (type == "IDAT") {
      idat += data;
    } else if (type == "IEND") {
      end = true;
    }
    at += 12 + len;
  }
  SW_CHECK_DATA(colour >= 0 && w > 0 && h > 0, what, ": PNG without a valid IHDR");
  const size_t bpp = colour == 0 ? 1 : colour == 2 ? 3 : 4;
  const size_t stride = w * bpp;
  std::string raw((stride + 1) * h, '\0');
  uLongf rlen = static_cast<uLongf>(raw.size());
  SW_CHECK_DATA(uncompress(reinterpret_cast<Bytef*>(&raw[0]), &rlen, reinterpret_cast<const Bytef*>(idat.data()),
                           static_cast<uLong>(idat.size())) == Z_OK &&
                    rlen == raw.size(),
                what, ": corrupt PNG image data");
  PngImage img;
  img.width = static_cast<int>(w);
  img.height = static_cast<int>(h);
  img.rgb.resize(static_cast<size_t>(w) * h * 3);
  std::vector<uint8_t> prev(stride, 0), cur(stride);
  for (uint32_t y = 0; y < h; ++y) {
    const uint8_t* src = reinterpret_cast<const uint8_t*>(raw.data()) + y * (stride + 1);
    const int f = src[0];
    SW_CHECK_DATA(f <= 4, what, ": bad filter type ", f, " in row ", y);
    for (size_t i = 0; i < stride; ++i)
      cur[i] = static_cast<uint8_t>(src[1 + i] + predict(f, cur.data(), prev.data(), i, bpp));
    for (uint32_t x = 0; x < w; ++x) {
      const uint8_t* p = &cur[x * bpp];
      uint8_t* q = &img.rgb[(static_cast<size_t>(y) * w + x) * 3];
      q[0] = p[0];
      q[1] = bpp == 1 ? p[0] : p[1];
      q[2] = bpp == 1 ? p[0] : p[2];
    }
    prev.swap(cur);
  }
  return img;
}

}  // namespace sw
