// .npy / .npz reader and writer: own ZIP container parsing, zlib raw inflate/deflate (see npz.h).
#include "io/npz.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "io/files.h"
#include "io/json.h"

namespace sw {

namespace {


uint16_t u16(const std::string& s, size_t o) {
  return static_cast<uint16_t>(static_cast<uint8_t>(s[o]) | (static_cast<uint8_t>(s[o + 1]) << 8));
}
uint32_t u32(const std::string& s, size_t o) {
  return static_cast<uint32_t>(u16(s, o)) | (static_cast<uint32_t>(u16(s, o + 2)) << 16);
}
uint64_t u64(const std::string& s, size_t o) {
  return static_cast<uint64_t>(u32(s, o)) | (static_cast<uint64_t>(u32(s, o + 4)) << 32);
}
void put16(std::string& s, uint32_t v) {
  s += static_cast<char>(v & 0xFF);
  s += static_cast<char>((v >> 8) & 0xFF);
}
void put32(std::string& s, uint32_t v) {
  put16(s, v & 0xFFFF);
  put16(s, v >> 16);
}

struct ZipEntry {
  std::string name;
  uint16_t method = 0, flags = 0;
  uint32_t crc = 0;
  uint64_t csize = 0, usize = 0, local_offset = 0;
};

std::vector<ZipEntry> zip_directory(const std::string& z, const std::string& path) {
  if (z.size() < 22) SW_THROW(DataError, path, ": not a ZIP/.npz archive (", z.size(), " bytes, too short)");
  size_t eocd = std::string::npos;
  size_t lo = z.size() > 22 + 65535 ? z.size() - 22 - 65535 : 0;
  for (size_t i = z.size() - 22 + 1; i-- > lo;) {
    if (u32(z, i) == 0x06054b50) {
      eocd = i;
      break;
    }
  }
  if (eocd == std::string::npos)
    SW_THROW(DataError, path, ": not a ZIP/.npz archive or truncated (no end-of-central-directory record)");
  uint64_t entries = u16(z, eocd + 10);
  uint64_t cd_size = u32(z, eocd + 12);
  uint64_t cd_off = u32(z, eocd + 16);
  if ((entries == 0xFFFF || cd_size == 0xFFFFFFFFu || cd_off == 0xFFFFFFFFu) && eocd >= 20 &&
      u32(z, eocd - 20) == 0x07064b50) {
    uint64_t z64 = u64(z, eocd - 20 + 8);
    if (z64 > z.size() - 56 || u32(z, z64) != 0x06064b50)  // z.size() >= 22 + 20 here
      SW_THROW(DataError, path, ": corrupt ZIP64 end-of-central-directory record");
    entries = u64(z, z64 + 32);
    cd_size = u64(z, z64 + 40);
    cd_off = u64(z, z64 + 48);
  }
  if (cd_off > z.size() || cd_size > z.size() - cd_off)  // (no overflow with 64-bit values from a ZIP64 record)
    SW_THROW(DataError, path, ": truncated or corrupt ZIP (central directory at ", cd_off, "+", cd_size,
             " lies beyond the file size ", z.size(), ")");
  std::vector<ZipEntry> out;
  size_t p = cd_off;
  for (uint64_t e = 0; e < entries; ++e) {
    if (p > z.size() || z.size() - p < 46 || u32(z, p) != 0x02014b50)
      SW_THROW(DataError, path, ": corrupt ZIP central directory (entry ", e, " at byte ", p, ")");
    ZipEntry en;
    en.flags = u16(z, p + 8);
    en.method = u16(z, p + 10);
    en.crc = u32(z, p + 16);
    en.csize = u32(z, p + 20);
    en.usize = u32(z, p + 24);
    size_t nlen = u16(z, p + 28), xlen = u16(z, p + 30), clen = u16(z, p + 32);
    en.local_offset = u32(z, p + 42);
    if (p + 46 + nlen + xlen + clen > z.size()) SW_THROW(DataError, path, ": corrupt ZIP central directory entry ", e);
    en.name = z.substr(p + 46, nlen);
    // ZIP64 extended information extra field (id 1)
    size_t x = p + 46 + nlen, xend = x + xlen;
    while (x + 4 <= xend) {
      uint16_t id = u16(z, x), sz = u16(z, x + 2);
      if (id == 1) {
        size_t q = x + 4;
        const size_t fend = std::min(x + 4 + sz, xend);  // a corrupt size must not read past the extra field
        if (en.usize == 0xFFFFFFFFu && q + 8 <= fend) en.usize = u64(z, q), q += 8;
        if (en.csize == 0xFFFFFFFFu && q + 8 <= fend) en.csize = u64(z, q), q += 8;
        if (en.local_offset == 0xFFFFFFFFu && q + 8 <= fend) en.local_offset = u64(z, q), q += 8;
      }
      x += 4 + sz;
    }
    out.push_back(en);
    p += 46 + nlen + xlen + clen;
  }
  return out;
}

std::string extract(const std::string& z, const ZipEntry& en, const std::string& path) {
  const std::string what = path + " member '" + en.name + "'";
  if (en.flags & 1) SW_THROW(DataError, what, ": encrypted ZIP members are not supported");
  const uint64_t lo = en.local_offset;
  if (lo > z.size() || z.size() - lo < 30 || u32(z, lo) != 0x04034b50)
    SW_THROW(DataError, what, ": corrupt ZIP (no local header at byte ", lo, ")");
  const uint64_t data = lo + 30 + u16(z, lo + 26) + u16(z, lo + 28);
  if (data > z.size() || en.csize > z.size() - data)
    SW_THROW(DataError, what, ": truncated file (member data needs bytes ", data, "..", data + en.csize,
             ", file has ", z.size(), ")");
  std::string out;
  if (en.method == 0) {
    if (en.csize != en.usize) SW_THROW(DataError, what, ": corrupt STORED member (sizes differ)");
    out = z.substr(data, en.csize);
  } else if (en.method == 8) {
    // DEFLATE expands at most ~1032:1; a larger declared size is corruption (and must not allocate gigabytes)
    if (en.usize > 1032 * en.csize + 1024 || en.usize > 0xFFFFFFFFu)
      SW_THROW(DataError, what, ": corrupt ZIP member sizes (", en.csize, " compressed bytes cannot inflate to ",
               en.usize, ")");
    out.resize(en.usize);
    z_stream s;
    std::memset(&s, 0, sizeof(s));
    if (inflateInit2(&s, -MAX_WBITS) != Z_OK) SW_THROW(DataError, what, ": zlib inflateInit2 failed");
    s.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(z.data() + data));
    s.avail_in = static_cast<uInt>(en.csize);
    s.next_out = reinterpret_cast<Bytef*>(out.data());
    s.avail_out = static_cast<uInt>(out.size());
    int rc = inflate(&s, Z_FINISH);
    size_t produced = s.total_out;
    inflateEnd(&s);
    if (rc != Z_STREAM_END || produced != en.usize)
      SW_THROW(DataError, what, ": corrupt DEFLATE data (zlib status ", rc, ", ", produced, " of ", en.usize,
               " bytes inflated)");
  } else {
    SW_THROW(DataError, what, ": unsupported ZIP compression method ", en.method, " (expected 0 STORED or 8 DEFLATE)");
  }
  uint32_t crc = static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(out.data()),
                                             static_cast<uInt>(out.size())));
  if (crc != en.crc) SW_THROW(DataError, what, ": CRC-32 mismatch (corrupt member data)");
  return out;
}

// ---- .npy header: a Python dict literal
struct HeaderParser {
  const std::string& s;
  size_t p = 0;
  const std::string& what;
  [[noreturn]] void fail(const std::string& m) const {
    SW_THROW(DataError, what, ": bad .npy header (", m, ") in \"", s, "\"");
  }
  void ws() {
    while (p < s.size() && (s[p] == ' ' || s[p] == '\n' || s[p] == '\t')) ++p;
  }
  bool eat(char c) {
    ws();
    if (p < s.size() && s[p] == c) {
      ++p;
      return true;
    }
    return false;
  }
  std::string str() {
    ws();
    if (p >= s.size() || (s[p] != '\'' && s[p] != '"')) fail("expected a quoted string");
    char q = s[p++];
    size_t e = s.find(q, p);
    if (e == std::string::npos) fail("unterminated string");
    std::string out = s.substr(p, e - p);
    p = e + 1;
    return out;
  }
};

}  // namespace

int64_t NpyArray::numel() const {
  int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

std::string NpyArray::shape_str() const {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) s += ",";
  return s + ")";
}

NpyArray parse_npy(const std::string& b, const std::string& what) {
  if (b.size() < 10 || b.compare(0, 6, "\x93NUMPY") != 0)
    SW_THROW(DataError, what, ": not a .npy array (missing \\x93NUMPY magic)");
  int major = static_cast<uint8_t>(b[6]);
  size_t hlen, hstart;
  if (major == 1) {
    hlen = u16(b, 8);
    hstart = 10;
  } else if (major == 2 || major == 3) {
    if (b.size() < 12) SW_THROW(DataError, what, ": truncated .npy header");
    hlen = u32(b, 8);
    hstart = 12;
  } else {
    SW_THROW(DataError, what, ": unsupported .npy format version ", major, " (expected 1, 2 or 3)");
  }
  if (hstart + hlen > b.size()) SW_THROW(DataError, what, ": truncated .npy header (", hlen, " bytes announced)");
  std::string header = b.substr(hstart, hlen);
  NpyArray a;
  HeaderParser hp{header, 0, what};
  bool got_descr = false, got_fo = false, got_shape = false;
  if (!hp.eat('{')) hp.fail("expected '{'");
  while (!hp.eat('}')) {
    std::string key = hp.str();
    if (!hp.eat(':')) hp.fail("expected ':'");
    hp.ws();
    if (key == "descr") {
      if (hp.p < header.size() && header[hp.p] == '[') hp.fail("structured dtypes are not supported");
      a.descr = hp.str();
      got_descr = true;
    } else if (key == "fortran_order") {
      if (header.compare(hp.p, 4, "True") == 0) {
        a.fortran_order = true;
        hp.p += 4;
      } else if (header.compare(hp.p, 5, "False") == 0) {
        hp.p += 5;
      } else {
        hp.fail("fortran_order must be True or False");
      }
      got_fo = true;
    } else if (key == "shape") {
      if (!hp.eat('(')) hp.fail("shape must be a tuple");
      while (!hp.eat(')')) {
        hp.ws();
        size_t s0 = hp.p;
        while (hp.p < header.size() && header[hp.p] >= '0' && header[hp.p] <= '9') ++hp.p;
        if (hp.p == s0) hp.fail("shape entries must be non-negative integers");
        if (hp.p - s0 > 12) hp.fail("shape entry " + header.substr(s0, hp.p - s0) + " is too large");
        a.shape.push_back(std::stoll(header.substr(s0, hp.p - s0)));  // <= 12 digits: no overflow
        hp.eat(',');
      }
      got_shape = true;
    } else {
      hp.fail("unexpected key '" + key + "'");
    }
    hp.eat(',');
  }
  if (!got_descr || !got_fo || !got_shape) hp.fail("needs 'descr', 'fortran_order' and 'shape'");
  if (a.descr.size() < 3) SW_THROW(DataError, what, ": unsupported dtype '", a.descr, "'");
  char order = a.descr[0];
  const std::string size_digits = a.descr.substr(2);
  if (size_digits.empty() || size_digits.size() > 6 ||
      size_digits.find_first_not_of("0123456789") != std::string::npos || size_digits == std::string(size_digits.size(), '0'))
    SW_THROW(DataError, what, ": unsupported dtype '", a.descr, "' (expected <order><kind><item size>, e.g. '|u1')");
  a.item_size = static_cast<size_t>(std::stoul(size_digits));
  if (order == '>' && a.item_size > 1)
    SW_THROW(DataError, what, ": big-endian dtype '", a.descr, "' is not supported");
  // the element count of a corrupt header can overflow: bound it by the bytes actually present
  const size_t have_bytes = b.size() - hstart - hlen;
  uint64_t count = 1;
  for (int64_t d : a.shape) {
    if (d != 0 && count > (uint64_t(1) << 50) / static_cast<uint64_t>(d))
      SW_THROW(DataError, what, ": array shape ", a.shape_str(), " is too large");
    count *= static_cast<uint64_t>(d);
  }
  if (count > have_bytes / a.item_size + 1)
    SW_THROW(DataError, what, ": truncated array data: shape ", a.shape_str(), " of '", a.descr, "' needs ",
             count, " elements of ", a.item_size, " bytes, found ", have_bytes, " bytes");
  size_t need = static_cast<size_t>(count) * a.item_size;
  size_t have = b.size() - hstart - hlen;
  if (have != need)
    SW_THROW(DataError, what, ": ", have < need ? "truncated" : "oversized", " array data: shape ", a.shape_str(),
             " of '", a.descr, "' needs ", need, " bytes, found ", have);
  a.data.assign(b.begin() + static_cast<std::ptrdiff_t>(hstart + hlen), b.end());
  return a;
}

std::string serialize_npy(const NpyArray& a) {
  std::string h = "{'descr': '" + a.descr + "', 'fortran_order': " + (a.fortran_order ? "True" : "False") +
                  ", 'shape': " + a.shape_str() + ", }";
  size_t total = 10 + h.size() + 1;
  h.append((64 - total % 64) % 64, ' ');
  h += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  put16(out, static_cast<uint32_t>(h.size()));
  out += h;
  out.append(reinterpret_cast<const char*>(a.data.data()), a.data.size());
  return out;
}

NpyArray read_npy_file(const std::string& path) { return parse_npy(json::read_text_file(path), path); }

std::vector<std::string> list_zip_members(const std::string& path) {
  std::string z = json::read_text_file(path);
  std::vector<std::string> names;
  for (const auto& e : zip_directory(z, path)) names.push_back(e.name);
  return names;
}

std::string read_zip_member(const std::string& path, const std::string& member) {
  std::string z = json::read_text_file(path);
  auto dir = zip_directory(z, path);
  std::string names;
  for (const auto& e : dir) {
    if (e.name == member) return extract(z, e, path);
    names += (names.empty() ? "" : ", ") + e.name;
  }
  SW_THROW(DataError, path, ": no member '", member, "' (members: ", names, ")");
}

NpyArray read_npy_member(const std::string& path, const std::string& name) {
  std::string member = name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0 ? name : name + ".npy";
  return parse_npy(read_zip_member(path, member), path + " member '" + member + "'");
}

std::string npz_bytes(const std::vector<std::pair<std::string, NpyArray>>& members, bool deflate) {
  std::string out, cd;
  for (const auto& m : members) {
    std::string name = m.first + ".npy";
    std::string raw = serialize_npy(m.second);
    uint32_t crc = static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(raw.data()),
                                               static_cast<uInt>(raw.size())));
    std::string data = raw;
    if (deflate) {
      z_stream s;
      std::memset(&s, 0, sizeof(s));
      if (deflateInit2(&s, Z_DEFAULT_COMPRESSION, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY) != Z_OK)
        SW_THROW(Error, "npz: zlib deflateInit2 failed");
      data.resize(deflateBound(&s, static_cast<uLong>(raw.size())));
      s.next_in = reinterpret_cast<Bytef*>(raw.data());
      s.avail_in = static_cast<uInt>(raw.size());
      s.next_out = reinterpret_cast<Bytef*>(data.data());
      s.avail_out = static_cast<uInt>(data.size());
      int rc = ::deflate(&s, Z_FINISH);
      data.resize(s.total_out);
      deflateEnd(&s);
      if (rc != Z_STREAM_END) SW_THROW(Error, "npz: zlib deflate failed (", rc, ")");
    }
    uint32_t offset = static_cast<uint32_t>(out.size());
    uint16_t method = deflate ? 8 : 0;
    put32(out, 0x04034b50);
    put16(out, 20);
    put16(out, 0);
    put16(out, method);
    put16(out, 0);
    put16(out, 0x21);
    put32(out, crc);
    put32(out, static_cast<uint32_t>(data.size()));
    put32(out, static_cast<uint32_t>(raw.size()));
    put16(out, static_cast<uint32_t>(name.size()));
    put16(out, 0);
    out += name;
    out += data;
    put32(cd, 0x02014b50);
    put16(cd, 20);
    put16(cd, 20);
    put16(cd, 0);
    put16(cd, method);
    put16(cd, 0);
    put16(cd, 0x21);
    put32(cd, crc);
    put32(cd, static_cast<uint32_t>(data.size()));
    put32(cd, static_cast<uint32_t>(raw.size()));
    put16(cd, static_cast<uint32_t>(name.size()));
    put16(cd, 0);
    put16(cd, 0);
    put16(cd, 0);
    put16(cd, 0);
    put32(cd, 0);
    put32(cd, offset);
    cd += name;
  }
  uint32_t cd_off = static_cast<uint32_t>(out.size());
  out += cd;
  put32(out, 0x06054b50);
  put16(out, 0);
  put16(out, 0);
  put16(out, static_cast<uint32_t>(members.size()));
  put16(out, static_cast<uint32_t>(members.size()));
  put32(out, static_cast<uint32_t>(cd.size()));
  put32(out, cd_off);
  put16(out, 0);
  return out;
}

NpyArray uint8_array(std::vector<int64_t> shape, std::vector<uint8_t> data) {
  NpyArray a;
  a.descr = "|u1";
  a.shape = std::move(shape);
  SW_CHECK(a.numel() == static_cast<int64_t>(data.size()), "npy: data size ", data.size(), " != product of shape ",
           a.shape_str(), " (", a.numel(), ")");
  a.data = std::move(data);
  return a;
}

NpyArray uint16_array(std::vector<int64_t> shape, const std::vector<uint16_t>& data) {
  NpyArray a;
  a.descr = "<u2";
  a.item_size = 2;
  a.shape = std::move(shape);
  SW_CHECK(a.numel() == static_cast<int64_t>(data.size()), "npy: data size ", data.size(), " != product of shape ",
           a.shape_str(), " (", a.numel(), ")");
  a.data.resize(data.size() * 2);
  for (size_t i = 0; i < data.size(); ++i) {  // little-endian whatever the host
    a.data[2 * i] = uint8_t(data[i] & 0xff);
    a.data[2 * i + 1] = uint8_t(data[i] >> 8);
  }
  return a;
}

void write_npz(const std::string& path, const std::vector<std::pair<std::string, NpyArray>>& members,
               bool deflate) {
  write_file_bytes(path, npz_bytes(members, deflate));
}

namespace {

std::vector<uint8_t> occ_member(const std::string& z, const std::vector<ZipEntry>& dir, const std::string& path,
                                const std::string& name, uint8_t max_value) {
  const std::string member = name + ".npy";
  const ZipEntry* en = nullptr;
  for (const auto& e : dir)
    if (e.name == member) en = &e;
  const std::string what = path + " member '" + member + "'";
  NpyArray a = parse_npy(extract(z, *en, path), what);
  if (a.descr != "|u1" && a.descr != "|b1" && a.descr != "<u1" && a.descr != "<b1")
    SW_THROW(DataError, what, ": dtype '", a.descr, "', expected '|u1' or '|b1' (Occ3D labels)");
  if (a.fortran_order) SW_THROW(DataError, what, ": fortran_order True, expected C order");
  if (a.shape != std::vector<int64_t>{occ::kGridX, occ::kGridY, occ::kGridZ})
    SW_THROW(DataError, what, ": shape ", a.shape_str(), ", expected (200, 200, 16)");
  for (size_t i = 0; i < a.data.size(); ++i)
    if (a.data[i] > max_value)
      SW_THROW(DataError, what, ": value ", int(a.data[i]), " at voxel ", i, " exceeds ", int(max_value));
  return std::move(a.data);
}

}  // namespace

Occ3DLabels read_occ3d_labels(const std::string& path, bool with_masks) {
  std::string z = json::read_text_file(path);
  auto dir = zip_directory(z, path);
  std::string names;
  for (const auto& e : dir) names += (names.empty() ? "" : ", ") + e.name;
  for (const char* m : {"semantics", "mask_lidar", "mask_camera"}) {
    if (!with_masks && std::string(m) != "semantics") continue;
    bool found = false;
    for (const auto& e : dir) found = found || e.name == std::string(m) + ".npy";
    if (!found)
      SW_THROW(DataError, path, ": not an Occ3D labels.npz: member '", m,
               ".npy' is missing (expected semantics, mask_lidar, mask_camera; found ", names, ")");
  }
  Occ3DLabels l;
  l.semantics = occ_member(z, dir, path, "semantics", occ::kFree);
  if (with_masks) {
    l.mask_lidar = occ_member(z, dir, path, "mask_lidar", 1);
    l.mask_camera = occ_member(z, dir, path, "mask_camera", 1);
  }
  return l;
}

void write_occ3d_labels(const std::string& path, const std::vector<uint8_t>& semantics, bool deflate) {
  SW_CHECK(static_cast<int64_t>(semantics.size()) == occ::kGridVoxels, "write_occ3d_labels: ", semantics.size(),
           " values, expected ", occ::kGridVoxels);
  NpyArray s;
  s.descr = "|u1";
  s.shape = {occ::kGridX, occ::kGridY, occ::kGridZ};
  s.data = semantics;
  NpyArray m = s;
  std::fill(m.data.begin(), m.data.end(), 1);
  write_npz(path, {{"semantics", s}, {"mask_lidar", m}, {"mask_camera", m}}, deflate);
}

}  // namespace sw
