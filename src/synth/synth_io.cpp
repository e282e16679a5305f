// NPZ / JPEG / PNG writers (see synth_io.h).
#include "synth/synth_io.h"

#include <jpeglib.h>
#include <zlib.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/error.h"

namespace sw::synth {

namespace {

void put16(std::string& s, uint32_t v) {
  s.push_back(char(v & 0xff));
  s.push_back(char((v >> 8) & 0xff));
}
void put32(std::string& s, uint32_t v) {
  put16(s, v & 0xffff);
  put16(s, v >> 16);
}
void put32be(std::string& s, uint32_t v) {
  for (int k = 3; k >= 0; --k) s.push_back(char((v >> (8 * k)) & 0xff));
}

std::string raw_deflate(const std::string& in, int level) {
  z_stream zs{};
  SW_CHECK(deflateInit2(&zs, level, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) == Z_OK, "synth: deflateInit2 failed");
  std::string out(deflateBound(&zs, uLong(in.size())), '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  zs.avail_in = uInt(in.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = uInt(out.size());
  int rc = deflate(&zs, Z_FINISH);
  deflateEnd(&zs);
  SW_CHECK(rc == Z_STREAM_END, "synth: deflate failed (", rc, ")");
  out.resize(zs.total_out);
  return out;
}

}  // namespace

std::string npy_bytes(const std::vector<int64_t>& shape, const std::vector<uint8_t>& data) {
  std::string dims;
  int64_t count = 1;
  for (size_t k = 0; k < shape.size(); ++k) {
    dims += (k ? ", " : "") + std::to_string(shape[k]);
    count *= shape[k];
  }
  if (shape.size() == 1) dims += ",";  // numpy writes (5,) and (200, 200, 16)
  SW_CHECK(count == int64_t(data.size()), "synth: npy data size ", data.size(), " != product of shape ", count);
  std::string dict = "{'descr': '|u1', 'fortran_order': False, 'shape': (" + dims + "), }";
  size_t total = 10 + dict.size() + 1;
  size_t pad = (64 - total % 64) % 64;
  dict.append(pad, ' ');
  dict.push_back('\n');
  std::string out("\x93NUMPY\x01\x00", 8);
  put16(out, uint32_t(dict.size()));
  out += dict;
  out.append(reinterpret_cast<const char*>(data.data()), data.size());
  return out;
}

std::string npz_bytes(const std::vector<NpyMember>& members, int level) {
  std::string zip, central;
  for (const NpyMember& m : members) {
    SW_CHECK(m.data, "synth: npz member ", m.name, " has no data");
    std::string raw = npy_bytes(m.shape, *m.data);
    std::string comp = raw_deflate(raw, level);
    uint32_t crc = uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(raw.data()), uInt(raw.size())));
    std::string fname = m.name + ".npy";
    uint32_t offset = uint32_t(zip.size());
    const uint32_t dos_time = 0, dos_date = (0u << 9) | (1u << 5) | 1u;  // 1980-01-01 00:00:00
    put32(zip, 0x04034b50);
    put16(zip, 20);  // version needed
    put16(zip, 0);   // flags
    put16(zip, 8);   // deflate
    put16(zip, dos_time);
    put16(zip, dos_date);
    put32(zip, crc);
    put32(zip, uint32_t(comp.size()));
    put32(zip, uint32_t(raw.size()));
    put16(zip, uint32_t(fname.size()));
    put16(zip, 0);
    zip += fname;
    zip += comp;
    put32(central, 0x02014b50);
    put16(central, 20);  // version made by
    put16(central, 20);
    put16(central, 0);
    put16(central, 8);
    put16(central, dos_time);
    put16(central, dos_date);
    put32(central, crc);
    put32(central, uint32_t(comp.size()));
    put32(central, uint32_t(raw.size()));
    put16(central, uint32_t(fname.size()));
    put16(central, 0);  // extra
    put16(central, 0);  // comment
    put16(central, 0);  // disk
    put16(central, 0);  // internal attributes
    put32(central, 0);  // external attributes
    put32(central, offset);
    central += fname;
  }
  uint32_t cd_offset = uint32_t(zip.size());
  zip += central;
  put32(zip, 0x06054b50);
  put16(zip, 0);
  put16(zip, 0);
  put16(zip, uint32_t(members.size()));
  put16(zip, uint32_t(members.size()));
  put32(zip, uint32_t(central.size()));
  put32(zip, cd_offset);
  put16(zip, 0);
  return zip;
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  std::ofstream f(path, std::ios::binary);
  if (!f) SW_THROW(DataError, "cannot open ", path, " for writing");
  f.write(bytes.data(), std::streamsize(bytes.size()));
  if (!f) SW_THROW(DataError, "write failed: ", path);
}

std::string jpeg_bytes(const std::vector<uint8_t>& rgb, int width, int height, int quality) {
  SW_CHECK(rgb.size() == size_t(width) * height * 3, "synth: jpeg buffer size mismatch");
  jpeg_compress_struct cinfo;
  jpeg_error_mgr jerr;
  cinfo.err = jpeg_std_error(&jerr);
  jpeg_create_compress(&cinfo);
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  jpeg_mem_dest(&cinfo, &buf, &size);
  cinfo.image_width = JDIMENSION(width);
  cinfo.image_height = JDIMENSION(height);
  cinfo.input_components = 3;
  cinfo.in_color_space = JCS_RGB;
  jpeg_set_defaults(&cinfo);
  jpeg_set_quality(&cinfo, quality, TRUE);
  jpeg_start_compress(&cinfo, TRUE);
  while (cinfo.next_scanline < cinfo.image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(&rgb[size_t(cinfo.next_scanline) * width * 3]);
    jpeg_write_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_compress(&cinfo);
  std::string out(reinterpret_cast<char*>(buf), size);
  jpeg_destroy_compress(&cinfo);
  free(buf);
  return out;
}

std::vector<uint8_t> read_jpeg(const std::string& path, int* width, int* height) {
  std::ifstream f(path, std::ios::binary);
  if (!f) SW_THROW(DataError, "cannot open JPEG ", path);
  std::string bytes((std::istreambuf_iterator<char>(f)), {});
  SW_CHECK_DATA(bytes.size() > 4 && uint8_t(bytes[0]) == 0xff && uint8_t(bytes[1]) == 0xd8, "not a JPEG file: ", path);
  jpeg_decompress_struct cinfo;
  jpeg_error_mgr jerr;
  cinfo.err = jpeg_std_error(&jerr);
  jpeg_create_decompress(&cinfo);
  jpeg_mem_src(&cinfo, reinterpret_cast<const unsigned char*>(bytes.data()), (unsigned long)bytes.size());
  jpeg_read_header(&cinfo, TRUE);
  cinfo.out_color_space = JCS_RGB;
  jpeg_start_decompress(&cinfo);
  *width = int(cinfo.output_width);
  *height = int(cinfo.output_height);
  std::vector<uint8_t> rgb(size_t(*width) * *height * 3);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = &rgb[size_t(cinfo.output_scanline) * *width * 3];
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  return rgb;
}

std::string png_bytes(const std::vector<uint8_t>& rgb, int width, int height) {
  SW_CHECK(rgb.size() == size_t(width) * height * 3, "synth: png buffer size mismatch");
  auto chunk = [](std::string& out, const char* type, const std::string& data) {
    put32be(out, uint32_t(data.size()));
    std::string td = std::string(type, 4) + data;
    out += td;
    put32be(out, uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(td.data()), uInt(td.size()))));
  };
  std::string out("\x89PNG\r\n\x1a\n", 8), ihdr;
  put32be(ihdr, uint32_t(width));
  put32be(ihdr, uint32_t(height));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8 bit, RGB, deflate, no filter, no interlace
  chunk(out, "IHDR", ihdr);
  std::string raw;
  raw.reserve(size_t(height) * (size_t(width) * 3 + 1));
  for (int y = 0; y < height; ++y) {
    raw.push_back('\0');
    raw.append(reinterpret_cast<const char*>(&rgb[size_t(y) * width * 3]), size_t(width) * 3);
  }
  uLongf bound = compressBound(uLong(raw.size()));
  std::string z(bound, '\0');
  SW_CHECK(compress2(reinterpret_cast<Bytef*>(z.data()), &bound, reinterpret_cast<const Bytef*>(raw.data()),
                     uLong(raw.size()), 9) == Z_OK,
           "synth: png compress failed");
  z.resize(bound);
  chunk(out, "IDAT", z);
  chunk(out, "IEND", "");
  return out;
}

}  // namespace sw::synth
