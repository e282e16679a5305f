// GIF89a (io/gif.h): the LZW coder, the container and the reader.
#include "io/gif.h"

#include <algorithm>

#include "core/error.h"
#include "io/files.h"

namespace sw {
namespace {

void put_u16(std::string& s, int v) {
  s.push_back(static_cast<char>(v & 0xff));
  s.push_back(static_cast<char>((v >> 8) & 0xff));
}

class BitWriter {
 public:
  void put(uint32_t code, int bits) {
    acc_ |= uint64_t(code) << nbits_;
    nbits_ += bits;
    while (nbits_ >= 8) {
      out_.push_back(static_cast<char>(acc_ & 0xff));
      acc_ >>= 8;
      nbits_ -= 8;
    }
  }
  std::string finish() {
    if (nbits_ > 0) out_.push_back(static_cast<char>(acc_ & 0xff));
    nbits_ = 0;
    acc_ = 0;
    return std::move(out_);
  }

 private:
  uint64_t acc_ = 0;
  int nbits_ = 0;
  std::string out_;
};

/// Open-addressing table (prefix code, byte) -> code for the encoder; cleared on every LZW reset.
class LzwTable {
 public:
  LzwTable() : keys_(kSize, -1), vals_(kSize, 0) {}
  void clear() { std::fill(keys_.begin(), keys_.end(), -1); }
  int find(int prefix, int byte) const {
    const int32_t key = (prefix << 8) | byte;
    for (size_t h = hash(key);; h = (h + 1) & (kSize - 1)) {
      if (keys_[h] == -1) return -1;
      if (keys_[h] == key) return vals_[h];
    }
  }
  void insert(int prefix, int byte, int code) {
    const int32_t key = (prefix << 8) | byte;
    size_t h = hash(key);
    while (keys_[h] != -1) h = (h + 1) & (kSize - 1);
    keys_[h] = key;
    vals_[h] = static_cast<int16_t>(code);
  }

 private:
  static constexpr size_t kSize = 16384;  // > 4 x 4096 entries: short probe chains
  static size_t hash(int32_t key) { return (static_cast<uint32_t>(key) * 2654435761u >> 8) & (kSize - 1); }
  std::vector<int32_t> keys_;
  std::vector<int16_t> vals_;
};

}  // namespace

std::string gif_lzw_encode(const std::vector<uint8_t>& indices, int min_code_size) {
  SW_CHECK(min_code_size >= 2 && min_code_size <= 8, "GIF LZW minimum code size ", min_code_size, " not in 2..8");
  const int clear = 1 << min_code_size, eoi = clear + 1;
  BitWriter bw;
  LzwTable table;
  int code_size = min_code_size + 1, next = clear + 2;
  bw.put(clear, code_size);
  if (indices.empty()) {
    bw.put(eoi, code_size);
    return bw.finish();
  }
  int prefix = indices[0];
  for (size_t i = 1; i < indices.size(); ++i) {
    const int c = indices[i];
    const int found = table.find(prefix, c);
    if (found >= 0) {
      prefix = found;
      continue;
    }
    bw.put(prefix, code_size);
    table.insert(prefix, c, next++);
    // the decoder adds its entry one code later, so the width grows once next exceeds 2^code_size
    if (next > (1 << code_size) && code_size < 12) ++code_size;
    if (next == 4096) {  // table full: reset
      bw.put(clear, code_size);
      table.clear();
      code_size = min_code_size + 1;
      next = clear + 2;
    }
    prefix = c;
  }
  bw.put(prefix, code_size);
  // the decoder adds an entry on reading that last code (unless it followed a clear): same width rule for EOI
  if (next != clear + 2 && next == (1 << code_size) && code_size < 12) ++code_size;
  bw.put(eoi, code_size);
  return bw.finish();
}

std::vector<uint8_t> gif_lzw_decode(const std::string& data, int min_code_size, size_t expected) {
  const int clear = 1 << min_code_size, eoi = clear + 1;
  std::vector<int> prefix(4096, -1);
  std::vector<uint8_t> suffix(4096), first(4096);
  for (int i = 0; i < clear; ++i) {
    suffix[i] = static_cast<uint8_t>(i);
    first[i] = static_cast<uint8_t>(i);
  }
  std::vector<uint8_t> out;
  out.reserve(expected);
  int code_size = min_code_size + 1, next = clear + 2, prev = -1;
  size_t bitpos = 0;
  const size_t nbits = data.size() * 8;
  std::vector<uint8_t> stack;
  while (true) {
    SW_CHECK_DATA(bitpos + code_size <= nbits, "GIF LZW stream ends without an end code");
    int code = 0;
    for (int b = 0; b < code_size; ++b, ++bitpos) code |= ((uint8_t(data[bitpos >> 3]) >> (bitpos & 7)) & 1) << b;
    if (code == clear) {
      code_size = min_code_size + 1;
      next = clear + 2;
      prev = -1;
      continue;
    }
    if (code == eoi) break;
    SW_CHECK_DATA(code < next || (code == next && prev >= 0), "GIF LZW code ", code, " beyond the table (", next, ")");
    int cur = code;
    stack.clear();
    if (code == next) {  // KwKwK case
      stack.push_back(first[prev]);
      cur = prev;
    }
    while (cur >= clear) {
      stack.push_back(suffix[cur]);
      cur = prefix[cur];
    }
    stack.push_back(static_cast<uint8_t>(cur));
    out.insert(out.end(), stack.rbegin(), stack.rend());
    if (prev >= 0 && next < 4096) {
      prefix[next] = prev;
      suffix[next] = stack.back();  // first byte of the current string
      first[next] = first[prev];
      ++next;
      if (next == (1 << code_size) && code_size < 12) ++code_size;
    }
    prev = code;
  }
  SW_CHECK_DATA(out.size() == expected, "GIF frame decodes to ", out.size(), " pixels, expected ", expected);
  return out;
}

GifEncoder::GifEncoder(int width, int height, std::vector<uint8_t> palette_rgb, int delay_cs)
    : w_(width), h_(height), delay_(delay_cs), palette_(std::move(palette_rgb)) {
  SW_CHECK(width > 0 && height > 0 && width < 65536 && height < 65536, "GIF size ", width, "x", height,
           " out of range");
  SW_CHECK(palette_.size() == 3 * 256, "GIF palette: 256 RGB entries (768 bytes) expected, got ", palette_.size(),
           " bytes");
}

void GifEncoder::add_frame(const std::vector<uint8_t>& idx) {
  SW_CHECK(idx.size() == static_cast<size_t>(w_) * h_, "GIF frame has ", idx.size(), " pixels, the animation is ", w_,
           "x", h_);
  // graphic control extension: disposal 1 (leave in place), no transparency
  body_ += std::string("\x21\xF9\x04\x04", 4);
  put_u16(body_, delay_);
  body_ += std::string("\x00\x00", 2);
  // image descriptor: full canvas, no local table, not interlaced
  body_.push_back('\x2C');
  put_u16(body_, 0);
  put_u16(body_, 0);
  put_u16(body_, w_);
  put_u16(body_, h_);
  body_.push_back('\x00');
  body_.push_back('\x08');  // LZW minimum code size
  const std::string lzw = gif_lzw_encode(idx, 8);
  for (size_t at = 0; at < lzw.size(); at += 255) {
    const size_t n = std::min<size_t>(255, lzw.size() - at);
    body_.push_back(static_cast<char>(n));
    body_.append(lzw, at, n);
  }
  body_.push_back('\x00');
  ++frames_;
}

std::string GifEncoder::bytes() const {
  std::string out = "GIF89a";
  put_u16(out, w_);
  put_u16(out, h_);
  out.push_back('\xF7');  // global table of 2^(7+1) entries, 8-bit colour resolution
  out.push_back('\x00');  // background index
  out.push_back('\x00');  // aspect ratio
  out.append(reinterpret_cast<const char*>(palette_.data()), palette_.size());
  out += std::string("\x21\xFF\x0BNETSCAPE2.0\x03\x01\x00\x00\x00", 19);  // loop forever
  out += body_;
  out.push_back('\x3B');
  return out;
}

GifImage decode_gif(const std::string& b, const std::string& what) {
  GifImage g;
  auto need = [&](size_t at, size_t n) { SW_CHECK_DATA(at + n <= b.size(), what, ": truncated GIF at byte ", at); };
  auto u8 = [&](size_t at) { return static_cast<int>(static_cast<uint8_t>(b[at])); };
  auto u16 = [&](size_t at) { return u8(at) | (u8(at + 1) << 8); };
  need(0, 13);
  SW_CHECK_DATA(b.compare(0, 6, "GIF89a") == 0 || b.compare(0, 6, "GIF87a") == 0, what, ": not a GIF file");
  g.width = u16(6);
  g.height = u16(8);
  const int packed = u8(10);
  size_t at = 13;
  SW_CHECK_DATA(packed & 0x80, what, ": no global colour table");
  const int ncol = 1 << ((packed & 7) + 1);
  need(at, 3 * ncol);
  g.palette_rgb.assign(b.begin() + static_cast<std::ptrdiff_t>(at), b.begin() + static_cast<std::ptrdiff_t>(at + 3 * ncol));
  at += 3 * ncol;
  auto sub_blocks = [&]() {  // the data sub-blocks from `at` up to the block terminator (length 0)
    std::string out;
    while (true) {
      need(at, 1);
      const int n = u8(at++);
      if (n == 0) return out;
      need(at, n);
      out.append(b, at, static_cast<size_t>(n));
      at += static_cast<size_t>(n);
    }
  };
  int delay = 0;
  while (true) {
    need(at, 1);
    const int block = u8(at++);
    if (block == 0x3B) break;
    if (block == 0x21) {
      need(at, 1);
      const int label = u8(at++);
      const std::string ext = sub_blocks();
      if (label == 0xF9 && ext.size() >= 4) delay = static_cast<uint8_t>(ext[1]) | (static_cast<uint8_t>(ext[2]) << 8);
      if (label == 0xFF && ext.compare(0, 11, "NETSCAPE2.0") == 0) g.loops = true;
    } else if (block == 0x2C) {
      need(at, 10);
      const int fx = u16(at), fy = u16(at + 2), fw = u16(at + 4), fh = u16(at + 6), fp = u8(at + 8);
      at += 9;
      SW_CHECK_DATA(fx == 0 && fy == 0 && fw == g.width && fh == g.height && !(fp & 0xC0), what,
                    ": only full-canvas frames without a local table or interlacing are decoded");
      const int mcs = u8(at++);
      const std::string data = sub_blocks();
      g.frames.push_back(gif_lzw_decode(data, mcs, static_cast<size_t>(fw) * fh));
      g.delays_cs.push_back(delay);
    } else {
      SW_THROW(DataError, what, ": unknown GIF block 0x", std::hex, block, " at byte ", std::dec, at - 1);
    }
  }
  return g;
}

}  // namespace sw
