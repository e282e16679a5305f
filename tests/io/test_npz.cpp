// .npz / .npy reader on the two real Occ3D frames, the flow-format file, and corrupted copies.
#include <algorithm>
#include <array>

#include "core/error.h"
#include "io/npz.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

namespace {
std::string cvpr_file(const std::string& shared) {
  return shared + "/realdata/CVPR2023-3D-Occupancy-Prediction/data/29796060110c4163b07f06eff4af0753/labels.npz";
}
std::string vis_file(const std::string& shared) { return shared + "/realdata/Occupancy-Vis/demo_data/3D_occupancy_data.npz"; }
std::array<int64_t, 18> histogram(const std::vector<uint8_t>& v) {
  std::array<int64_t, 18> h{};
  for (uint8_t x : v) h[x]++;
  return h;
}
std::string npz_error_of(const std::function<void()>& fn) { return sw::test::error_of<DataError>(fn); }
}  // namespace

TEST(Npz, RealOcc3DFrames) {
  SW_REQUIRE_REALDATA(shared);
  Occ3DLabels a = read_occ3d_labels(cvpr_file(shared));
  ASSERT_EQ(static_cast<int64_t>(a.semantics.size()), occ::kGridVoxels);
  auto h = histogram(a.semantics);
  // class histogram computed independently with numpy (np.bincount)
  std::array<int64_t, 18> expect = {169, 82, 0, 974, 1749, 0, 83, 0, 0, 0, 0, 8433, 0, 2610, 1007, 5286, 18699, 600908};
  EXPECT_EQ(h, expect);
  EXPECT_EQ(a.semantics[(100 * 200 + 100) * 16 + 0], 11);  // driveable surface under the ego
  EXPECT_EQ(a.semantics[(0 * 200 + 29) * 16 + 4], 15);    // first non-free voxel in C order
  EXPECT_EQ(std::count(a.mask_lidar.begin(), a.mask_lidar.end(), 1), 56601);
  EXPECT_EQ(std::count(a.mask_camera.begin(), a.mask_camera.end(), 1), 43355);

  Occ3DLabels b = read_occ3d_labels(vis_file(shared), /*with_masks=*/false);
  EXPECT_TRUE(b.mask_lidar.empty());
  auto hb = histogram(b.semantics);
  EXPECT_EQ(hb[17], 608893);
  EXPECT_EQ(hb[11], 8275);
  EXPECT_EQ(*std::max_element(b.semantics.begin(), b.semantics.end()), 17);
}

TEST(Npz, GenericMemberAccess) {
  SW_REQUIRE_REALDATA(shared);
  auto names = list_zip_members(cvpr_file(shared));
  EXPECT_EQ(names, (std::vector<std::string>{"semantics.npy", "mask_lidar.npy", "mask_camera.npy"}));
  NpyArray flow = read_npy_member(shared + "/realdata/Occupancy-Vis/demo_data/3D_occupancy_flow_data.npz", "flow");
  EXPECT_EQ(flow.descr, "<f4");
  EXPECT_EQ(flow.shape, (std::vector<int64_t>{200, 200, 16, 2}));
  EXPECT_EQ(flow.data.size(), 200u * 200 * 16 * 2 * 4);
  EXPECT_NE(npz_error_of([&] { read_npy_member(cvpr_file(shared), "nope"); }).find("no member 'nope.npy'"),
            std::string::npos);
}

TEST(Npz, RefusesFlowFormat) {
  SW_REQUIRE_REALDATA(shared);
  std::string f = shared + "/realdata/Occupancy-Vis/demo_data/3D_occupancy_flow_data.npz";
  std::string e = npz_error_of([&] { read_occ3d_labels(f); });
  EXPECT_NE(e.find("not an Occ3D labels.npz: member 'mask_lidar.npy' is missing"), std::string::npos) << e;
  EXPECT_NE(e.find("instances.npy"), std::string::npos) << e;
  e = npz_error_of([&] { read_occ3d_labels(f, false); });
  EXPECT_NE(e.find("member 'semantics.npy': dtype '<i4', expected '|u1' or '|b1'"), std::string::npos) << e;
}

TEST(Npz, RoundTripStoredAndDeflate) {
  TempDir d;
  std::vector<uint8_t> sem(occ::kGridVoxels, occ::kFree);
  sem[(3 * 200 + 4) * 16 + 5] = 4;
  sem[occ::kGridVoxels - 1] = 16;
  for (bool deflate : {false, true}) {
    std::string p = d / (deflate ? "d.npz" : "s.npz");
    write_occ3d_labels(p, sem, deflate);
    Occ3DLabels l = read_occ3d_labels(p);
    EXPECT_EQ(l.semantics, sem);
    EXPECT_EQ(std::count(l.mask_camera.begin(), l.mask_camera.end(), 1), occ::kGridVoxels);
  }
  // numpy can read what we write
  std::string py = SW_PYTHON;  // numpy only (no torch import: keeps the test fast)
  if (!py.empty() && sw::test::run(py + " -c 'import numpy'").code == 0) {
    auto r = sw::test::run(py + " -c \"import numpy as np; a=np.load('" + (d / "d.npz") +
                           "')['semantics']; print(a.shape, a[3,4,5], a[199,199,15], (a==17).sum())\"");
    EXPECT_EQ(r.output, "(200, 200, 16) 4 16 639998\n");
  }
}

TEST(Npz, Uint16MembersAreLittleEndianAndNumpyReadsThem) {
  TempDir d;
  const std::vector<uint16_t> v = {0, 1, 300, 65535, 4660, 7};
  const NpyArray a = uint16_array({2, 3}, v);
  EXPECT_EQ(a.descr, "<u2");
  EXPECT_EQ(a.item_size, 2u);
  ASSERT_EQ(a.data.size(), 12u);
  EXPECT_EQ(a.data[4], 0x2c);  // 300 = 0x012c
  EXPECT_EQ(a.data[5], 0x01);
  EXPECT_THROW(uint16_array({4}, v), Error);
  const std::string p = d / "u16.npz";
  write_npz(p, {{"depth", a}});
  const NpyArray back = read_npy_member(p, "depth");
  EXPECT_EQ(back.descr, "<u2");
  EXPECT_EQ(back.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(back.data, a.data);
  std::string py = SW_PYTHON;
  if (!py.empty() && sw::test::run(py + " -c 'import numpy'").code == 0) {
    auto r = sw::test::run(py + " -c \"import numpy as np; a=np.load('" + p +
                           "')['depth']; print(a.dtype, a.tolist())\"");
    EXPECT_EQ(r.output, "uint16 [[0, 1, 300], [65535, 4660, 7]]\n");
  }
}

TEST(Npz, NpyHeaderVersionsAndBadHeaders) {
  NpyArray a;
  a.descr = "<f4";
  a.shape = {2, 3};
  a.data.resize(24, 0);
  std::string v1 = serialize_npy(a);
  NpyArray b = parse_npy(v1, "x");
  EXPECT_EQ(b.shape, a.shape);
  EXPECT_EQ(b.item_size, 4u);
  // version 2: u32 header length
  std::string header = v1.substr(10, v1.size() - 10 - 24);
  std::string v2 = std::string("\x93NUMPY\x02\x00", 8);
  uint32_t hl = static_cast<uint32_t>(header.size());
  v2 += std::string(reinterpret_cast<const char*>(&hl), 4) + header + std::string(24, '\0');
  EXPECT_EQ(parse_npy(v2, "x").shape, a.shape);
  EXPECT_NE(npz_error_of([&] { parse_npy("garbage!!!!", "g.npy"); }).find("g.npy: not a .npy array"), std::string::npos);
  std::string truncated = v1.substr(0, v1.size() - 1);
  EXPECT_NE(npz_error_of([&] { parse_npy(truncated, "t.npy"); }).find("truncated array data: shape (2, 3) of '<f4' needs 24"),
            std::string::npos);
  std::string bad = v1;
  bad.replace(bad.find("'shape'"), 7, "'shapx'");
  EXPECT_NE(npz_error_of([&] { parse_npy(bad, "b.npy"); }).find("bad .npy header (unexpected key 'shapx')"),
            std::string::npos);
  std::string v9 = v1;
  v9[6] = 9;
  EXPECT_NE(npz_error_of([&] { parse_npy(v9, "v.npy"); }).find("unsupported .npy format version 9"), std::string::npos);
}

TEST(Npz, CorruptedCopiesOfRealFile) {
  SW_REQUIRE_REALDATA(shared);
  TempDir d;
  std::string good = sw::test::read_file(cvpr_file(shared));
  // truncated: cut in the middle of the archive (the central directory is lost)
  sw::test::write_file(d / "trunc.npz", good.substr(0, good.size() / 2));
  std::string e = npz_error_of([&] { read_occ3d_labels(d / "trunc.npz"); });
  EXPECT_NE(e.find("trunc.npz: not a ZIP/.npz archive or truncated"), std::string::npos) << e;
  // flipped bytes inside the first member's deflate stream
  std::string corrupt = good;
  for (size_t i = 200; i < 260; ++i) corrupt[i] = static_cast<char>(corrupt[i] ^ 0x5A);
  sw::test::write_file(d / "corrupt.npz", corrupt);
  e = npz_error_of([&] { read_occ3d_labels(d / "corrupt.npz"); });
  EXPECT_NE(e.find("corrupt.npz member 'semantics.npy'"), std::string::npos) << e;
  EXPECT_TRUE(e.find("corrupt DEFLATE") != std::string::npos || e.find("CRC-32") != std::string::npos) << e;
  // not a zip at all
  sw::test::write_file(d / "text.npz", std::string(100, 'x'));
  e = npz_error_of([&] { read_occ3d_labels(d / "text.npz"); });
  EXPECT_NE(e.find("text.npz: not a ZIP/.npz archive"), std::string::npos) << e;
  EXPECT_NE(npz_error_of([&] { read_occ3d_labels(d / "absent.npz"); }).find("absent.npz: cannot open file"),
            std::string::npos);
  // wrong shape
  NpyArray s;
  s.descr = "|u1";
  s.shape = {200, 200, 8};
  s.data.assign(200 * 200 * 8, 17);
  write_npz(d / "shape.npz", {{"semantics", s}, {"mask_lidar", s}, {"mask_camera", s}});
  e = npz_error_of([&] { read_occ3d_labels(d / "shape.npz"); });
  EXPECT_NE(e.find("shape (200, 200, 8), expected (200, 200, 16)"), std::string::npos) << e;
  // label out of range
  std::vector<uint8_t> sem(occ::kGridVoxels, 17);
  sem[7] = 18;
  write_occ3d_labels(d / "range.npz", sem);
  e = npz_error_of([&] { read_occ3d_labels(d / "range.npz"); });
  EXPECT_NE(e.find("value 18 at voxel 7 exceeds 17"), std::string::npos) << e;
}

namespace {

std::string npy_with_header(const std::string& dict, const std::string& payload) {
  std::string h = dict;
  h.append((64 - (10 + h.size() + 1) % 64) % 64, ' ');
  h += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  out += static_cast<char>(h.size() & 0xFF);
  out += static_cast<char>(h.size() >> 8);
  return out + h + payload;
}

std::string npy_error(const std::string& bytes) {
  try {
    parse_npy(bytes, "x.npy");
  } catch (const DataError& e) {
    return e.what();
  }
  return "(accepted)";
}

}  // namespace

// Inputs of the class found by fuzz_npz (docs/development.md, "Fuzzing"): each is a DataError, not an uncaught
// std::invalid_argument, an integer overflow that passes the size check, or a multi-GB allocation.
TEST(Npz, CorruptHeadersAndSizesFoundByFuzzing) {
  EXPECT_NE(npy_error(npy_with_header("{'descr': '|u\x01', 'fortran_order': False, 'shape': (2,), }", "ab"))
                .find("unsupported dtype"),
            std::string::npos);
  EXPECT_NE(npy_error(npy_with_header("{'descr': '<f0', 'fortran_order': False, 'shape': (2,), }", "ab"))
                .find("unsupported dtype"),
            std::string::npos);
  EXPECT_NE(npy_error(npy_with_header("{'descr': '|u1', 'fortran_order': False, 'shape': (99999999999999,), }", ""))
                .find("too large"),
            std::string::npos);
  // 2^32 * 2^32 * 2^32 * 2^32 wraps to 0 in 64 bits: must not pass as an empty array
  EXPECT_NE(npy_error(npy_with_header("{'descr': '|u1', 'fortran_order': False, 'shape': (4294967296, 4294967296, "
                                      "4294967296, 4294967296), }",
                                      ""))
                .find("too large"),
            std::string::npos);
  EXPECT_NE(npy_error(npy_with_header("{'descr': '<f8', 'fortran_order': False, 'shape': (1000000, 1000000), }", "x"))
                .find("truncated array data"),
            std::string::npos);
  // a DEFLATE member declaring 3 GB from a few bytes is refused before allocating
  TempDir d;
  NpyArray a;
  a.descr = "|u1";
  a.shape = {8};
  a.data.assign(8, 7);
  write_npz(d / "ok.npz", {{"x", a}}, true);
  std::string z = sw::test::read_file(d / "ok.npz");
  const size_t cd = z.rfind(std::string("PK\x01\x02", 4));
  ASSERT_NE(cd, std::string::npos);
  const size_t lh = 0;
  for (size_t off : {cd + 24, lh + 22}) {  // uncompressed size in the central directory and the local header
    const uint32_t big = 3000000000u;
    for (int i = 0; i < 4; ++i) z[off + i] = static_cast<char>((big >> (8 * i)) & 0xFF);
  }
  sw::test::write_file(d / "bomb.npz", z);
  try {
    read_npy_member(d / "bomb.npz", "x");
    ADD_FAILURE() << "accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("corrupt ZIP member sizes"), std::string::npos) << e.what();
  }
}
