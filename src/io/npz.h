// NumPy .npy / .npz reading (and writing, for tests and tools) without Python (docs/data-eval.md §4, §7).
//
// * ZIP: own parser of the end-of-central-directory record and central directory (ZIP64 extra fields
//   accepted, as numpy writes members with force_zip64), members STORED (0) or DEFLATE (8, inflated raw with
//   zlib), CRC-32 checked.
// * .npy: format versions 1.0, 2.0, 3.0; header dict with 'descr', 'fortran_order', 'shape'.
// * Occ3D labels.npz: members semantics / mask_lidar / mask_camera, each (200, 200, 16) uint8 ('|u1' or
//   '|b1'), C order, axes [x, y, z] of the ego frame; linear index (i*200 + j)*16 + k. Labels 0..17, 17 = free.
// Every failure throws sw::DataError naming the file (and member) and what was expected.
#pragma once
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/occ_labels.h"

namespace sw {

/// One array: raw little-endian C-order bytes plus its header fields.
struct NpyArray {
  std::string descr;           ///< numpy dtype string, e.g. "|u1", "<f4", "<i4"
  bool fortran_order = false;
  std::vector<int64_t> shape;  ///< () for a scalar
  std::vector<uint8_t> data;   ///< numel * item_size bytes
  size_t item_size = 1;

  int64_t numel() const;
  std::string shape_str() const;  ///< "(200, 200, 16)"
};

/// Parse .npy bytes. `what` names the source in errors ("file.npz member 'semantics'").
NpyArray parse_npy(const std::string& bytes, const std::string& what);
/// Serialize as .npy v1.0.
std::string serialize_npy(const NpyArray& a);

/// A .npy file on disk.
NpyArray read_npy_file(const std::string& path);

/// Member names of a ZIP archive ("semantics.npy", ...), in central-directory order.
std::vector<std::string> list_zip_members(const std::string& path);
/// Uncompressed bytes of one ZIP member (exact name).
std::string read_zip_member(const std::string& path, const std::string& member);

/// Array `name` of an .npz ("semantics" or "semantics.npy").
NpyArray read_npy_member(const std::string& path, const std::string& name);

/// The bytes of an .npz with the given (name without .npy, array) members, deflated (zlib level 6) or stored;
/// numpy.savez_compressed's layout (fixed 1980-01-01 timestamps, no extra fields), so equal arrays give equal bytes.
std::string npz_bytes(const std::vector<std::pair<std::string, NpyArray>>& members, bool deflate = true);

/// A uint8 array ('|u1', C order) of `shape`; throws sw::Error when data.size() is not the product of the shape.
NpyArray uint8_array(std::vector<int64_t> shape, std::vector<uint8_t> data);

/// A little-endian uint16 array ('<u2', C order) of `shape`; throws sw::Error as uint8_array.
NpyArray uint16_array(std::vector<int64_t> shape, const std::vector<uint16_t>& data);

/// Write npz_bytes(members, deflate) to `path` (parent folders created).
void write_npz(const std::string& path, const std::vector<std::pair<std::string, NpyArray>>& members,
               bool deflate = true);


/// An Occ3D-nuScenes labels.npz frame (docs/data-eval.md §4).
/// Each vector holds occ::kGridVoxels values in [x][y][z] C order.
struct Occ3DLabels {
  std::vector<uint8_t> semantics;    ///< 0..16 classes, 17 free
  std::vector<uint8_t> mask_lidar;   ///< 0/1 (loaded, unused by the model)
  std::vector<uint8_t> mask_camera;  ///< 0/1 (loaded, unused by the model)
};

/// Read and validate a labels.npz: members present, dtype |u1 or |b1, shape (200, 200, 16), C order,
/// semantics <= 17, masks 0/1. `with_masks` = false skips the two mask members.
Occ3DLabels read_occ3d_labels(const std::string& path, bool with_masks = true);

/// A labels.npz with the given semantics (masks all ones); for tests and the synthetic generator's users.
void write_occ3d_labels(const std::string& path, const std::vector<uint8_t>& semantics, bool deflate = true);

}  // namespace sw
