#include "io/tensorboard.h"

#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>

#include "core/error.h"

namespace sw {

namespace {
uint32_t crc_table[256];
bool init_table() {
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
    crc_table[i] = c;
  }
  return true;
}
const bool table_ready = init_table();

// protobuf wire-format helpers
void varint(std::string& out, uint64_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<char>(v));
}
void tag(std::string& out, int field, int wire) { varint(out, (static_cast<uint64_t>(field) << 3) | wire); }
void bytes_field(std::string& out, int field, const std::string& data) {
  tag(out, field, 2);
  varint(out, data.size());
  out += data;
}
template <class T>
void fixed_field(std::string& out, int field, T v) {
  tag(out, field, sizeof(T) == 8 ? 1 : 5);
  char buf[sizeof(T)];
  std::memcpy(buf, &v, sizeof(T));
  out.append(buf, sizeof(T));
}

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
}  // namespace

uint32_t crc32c(const void* data, size_t n) {
  (void)table_ready;
  const auto* p = static_cast<const unsigned char*>(data);
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) c = crc_table[(c ^ p[i]) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

uint32_t masked_crc32c(const void* data, size_t n) {
  uint32_t c = crc32c(data, n);
  return ((c >> 15) | (c << 17)) + 0xa282ead8u;
}

TensorBoardWriter::TensorBoardWriter(const std::string& dir) {
  std::filesystem::create_directories(dir);
  char host[256] = "localhost";
  ::gethostname(host, sizeof(host) - 1);
  path_ = (std::filesystem::path(dir) / ("events.out.tfevents." + std::to_string(static_cast<int64_t>(now_seconds())) +
                                         "." + host + ".sparseworld"))
              .string();
  out_.open(path_, std::ios::binary | std::ios::app);
  if (!out_) SW_THROW(Error, "cannot create TensorBoard event file ", path_);
  std::string ev;
  fixed_field<double>(ev, 1, now_seconds());
  bytes_field(ev, 3, "brain.Event:2");
  write_record(ev);
  flush();
}

void TensorBoardWriter::write_record(const std::string& payload) {
  uint64_t len = payload.size();
  char header[12];
  std::memcpy(header, &len, 8);
  uint32_t hcrc = masked_crc32c(header, 8);
  std::memcpy(header + 8, &hcrc, 4);
  out_.write(header, 12);
  out_.write(payload.data(), static_cast<std::streamsize>(payload.size()));
  uint32_t pcrc = masked_crc32c(payload.data(), payload.size());
  out_.write(reinterpret_cast<const char*>(&pcrc), 4);
}

void TensorBoardWriter::add_scalar(const std::string& name, double value, int64_t step, double wall_time) {
  std::string val;
  bytes_field(val, 1, name);                             // Summary.Value.tag
  fixed_field<float>(val, 2, static_cast<float>(value));  // Summary.Value.simple_value
  std::string summary;
  bytes_field(summary, 1, val);                          // Summary.value (repeated)
  std::string ev;
  fixed_field<double>(ev, 1, wall_time >= 0 ? wall_time : now_seconds());  // Event.wall_time
  tag(ev, 2, 0);
  varint(ev, static_cast<uint64_t>(step));               // Event.step
  bytes_field(ev, 5, summary);                           // Event.summary
  write_record(ev);
}

void TensorBoardWriter::flush() { out_.flush(); }

namespace {
struct Cursor {
  const std::string& s;
  size_t pos;
  size_t end;
  uint64_t varint() {
    uint64_t v = 0;
    int shift = 0;
    while (pos < end) {
      auto b = static_cast<unsigned char>(s[pos++]);
      v |= static_cast<uint64_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) return v;
      shift += 7;
    }
    return v;
  }
};
}  // namespace

std::vector<ScalarEvent> read_scalar_events(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) SW_THROW(DataError, "cannot open event file ", path);
  std::string data((std::istreambuf_iterator<char>(f)), {});
  std::vector<ScalarEvent> out;
  size_t pos = 0;
  while (pos < data.size()) {
    if (pos + 12 > data.size()) SW_THROW(DataError, path, ": truncated record header at byte ", pos);
    uint64_t len;
    uint32_t hcrc;
    std::memcpy(&len, data.data() + pos, 8);
    std::memcpy(&hcrc, data.data() + pos + 8, 4);
    if (hcrc != masked_crc32c(data.data() + pos, 8)) SW_THROW(DataError, path, ": bad length CRC at byte ", pos);
    if (pos + 12 + len + 4 > data.size()) SW_THROW(DataError, path, ": truncated record at byte ", pos);
    uint32_t pcrc;
    std::memcpy(&pcrc, data.data() + pos + 12 + len, 4);
    if (pcrc != masked_crc32c(data.data() + pos + 12, len)) SW_THROW(DataError, path, ": bad payload CRC at byte ", pos);
    // Event: find step (2) and summary (5) -> value (1) -> tag (1), simple_value (2)
    Cursor ev{data, pos + 12, pos + 12 + len};
    int64_t step = 0;
    std::vector<ScalarEvent> pending;
    while (ev.pos < ev.end) {
      uint64_t key = ev.varint();
      int field = static_cast<int>(key >> 3), wire = static_cast<int>(key & 7);
      if (wire == 0) {
        uint64_t v = ev.varint();
        if (field == 2) step = static_cast<int64_t>(v);
      } else if (wire == 1) {
        ev.pos += 8;
      } else if (wire == 5) {
        ev.pos += 4;
      } else if (wire == 2) {
        uint64_t n = ev.varint();
        if (field == 5) {
          Cursor sm{data, ev.pos, ev.pos + n};
          while (sm.pos < sm.end) {
            uint64_t k2 = sm.varint();
            uint64_t n2 = sm.varint();
            if ((k2 >> 3) == 1) {
              Cursor v{data, sm.pos, sm.pos + n2};
              ScalarEvent se{"", 0.f, 0};
              while (v.pos < v.end) {
                uint64_t k3 = v.varint();
                if ((k3 >> 3) == 1 && (k3 & 7) == 2) {
                  uint64_t n3 = v.varint();
                  se.tag = data.substr(v.pos, n3);
                  v.pos += n3;
                } else if ((k3 >> 3) == 2 && (k3 & 7) == 5) {
                  std::memcpy(&se.value, data.data() + v.pos, 4);
                  v.pos += 4;
                } else {
                  break;
                }
              }
              pending.push_back(se);
            }
            sm.pos += n2;
          }
        }
        ev.pos += n;
      } else {
        SW_THROW(DataError, path, ": unsupported protobuf wire type ", wire, " at byte ", ev.pos);
      }
    }
    for (auto& p : pending) {
      p.step = step;
      out.push_back(p);
    }
    pos += 12 + len + 4;
  }
  return out;
}

}  // namespace sw
