// Occupancy GT point sets (see occ_gt.h).
#include "data/occ_gt.h"

#include <array>
#include <cstring>

#include "core/error.h"

namespace sw {

namespace {

void check_grid(const torch::Tensor& semantics, const char* who) {
  SW_CHECK(semantics.dim() == 3 && semantics.size(0) == occ::kGridX && semantics.size(1) == occ::kGridY &&
               semantics.size(2) == occ::kGridZ && semantics.scalar_type() == torch::kUInt8,
           who, ": expected a (200, 200, 16) uint8 grid, got ", semantics.sizes(), " ", semantics.dtype());
}

void check_stack(const torch::Tensor& occ, const torch::Tensor& fut2cur, const char* who) {
  SW_CHECK(occ.dim() == 4 && occ.size(1) == occ::kGridX && occ.size(2) == occ::kGridY && occ.size(3) == occ::kGridZ &&
               occ.scalar_type() == torch::kUInt8,
           who, ": occ must be (F+1, 200, 200, 16) uint8, got ", occ.sizes());
  const int64_t F = occ.size(0) - 1;
  SW_CHECK(fut2cur.dim() == 3 && fut2cur.size(0) == F && fut2cur.size(1) == 4 && fut2cur.size(2) == 4, who,
           ": fut2cur must be (", F, ", 4, 4), got ", fut2cur.sizes());
}

/// Voxel-centre coordinates of the 200 x 200 x 16 grid, computed once with the tensor operations of the reference
/// ((i + 0.5) * 0.4 + lo, each step rounded to float32), so that the table lookups below give the same bits.
struct OccCentres {
  std::array<float, occ::kGridX> x;
  std::array<float, occ::kGridY> y;
  std::array<float, occ::kGridZ> z;
};

const OccCentres& occ_centres() {
  static const OccCentres c = [] {
    OccCentres r;
    auto fill = [](float* dst, int64_t n, float lo) {
      torch::Tensor v = (torch::arange(n, torch::kLong).to(torch::kFloat) + 0.5f) * 0.4f + torch::tensor({lo});
      std::memcpy(dst, v.data_ptr<float>(), sizeof(float) * static_cast<size_t>(n));
    };
    fill(r.x.data(), occ::kGridX, -40.f);
    fill(r.y.data(), occ::kGridY, -40.f);
    fill(r.z.data(), occ::kGridZ, -1.f);
    return r;
  }();
  return c;
}

constexpr uint64_t kFreeWord = 0x0101010101010101ULL * occ::kFree;  // eight free voxels

bool all_free(const uint8_t* p) {
  uint64_t w;
  std::memcpy(&w, p, sizeof w);
  return w == kFreeWord;
}

// The pieces of the stacked GT (docs/model.md §6.3) that the loader's implementation and the tensor reference share.

/// The order in which frames are written: t = 0, F, F-1, ..., 1 (a later write overwrites).
std::vector<int64_t> stack_order(int64_t F) {
  std::vector<int64_t> order = {0};
  for (int64_t t = F; t >= 1; --t) order.push_back(t);
  return order;
}

/// (N, 3) int64 extended-grid indices of frame t's points: moved into the current frame by T_{t->0} = f2c[t - 1]
/// for t > 0 (q = R·p + t), then torch '//' (floor division) of (q - min) by 0.4, in float32 as the reference.
torch::Tensor stack_indices(const torch::Tensor& points, const torch::Tensor& f2c, int64_t t) {
  torch::Tensor q = points;
  if (t > 0) {
    const torch::Tensor T = f2c[t - 1];
    q = torch::matmul(q, T.slice(0, 0, 3).slice(1, 0, 3).t()) + T.slice(0, 0, 3).select(1, 3);
  }
  const torch::Tensor lo = torch::tensor({-80.f, -60.f, -3.f});
  return torch::div(q - lo, 0.4, "floor").to(torch::kLong).contiguous();
}

/// Linear index of (a, b, c) in the extended grid, or -1 outside it.
int64_t stack_linear(const int64_t* abc) {
  const int64_t a = abc[0], b = abc[1], c = abc[2];
  if (a < 0 || a >= kStackX || b < 0 || b >= kStackY || c < 0 || c >= kStackZ) return -1;
  return (a * kStackY + b) * kStackZ + c;
}

/// The centre of extended-grid voxel `lin`, in the current ego frame (float32).
std::array<float, 3> stack_centre(int64_t lin) {
  const int64_t a = lin / (int64_t(kStackY) * kStackZ), b = (lin / kStackZ) % kStackY, c = lin % kStackZ;
  return {(static_cast<float>(a) + 0.5f) * 0.4f - 80.f, (static_cast<float>(b) + 0.5f) * 0.4f - 60.f,
          (static_cast<float>(c) + 0.5f) * 0.4f - 3.f};
}

/// The temporal filter: stamp_0, or x > 40, or (x > 35 and stamp_2), or (x > 30 and stamp_1).
bool keep_stacked(float x, bool s0, bool s1, bool s2) {
  return s0 || x > 40.f || (x > 35.f && s2) || (x > 30.f && s1);
}

OccPoints pack_stacked(std::vector<float>& pts, std::vector<int64_t>& labels, std::vector<uint8_t>& stamps,
                       int64_t S) {
  const int64_t N = static_cast<int64_t>(labels.size());
  OccPoints out;
  out.points = torch::from_blob(pts.data(), {N, 3}, torch::kFloat).clone();
  out.labels = torch::from_blob(labels.data(), {N}, torch::kLong).clone();
  out.stamps = torch::from_blob(stamps.data(), {N, S}, torch::kUInt8).clone();
  return out;
}

/// The stacked GT of precomputed single-frame sets with a per-voxel stamp mask of type Mask (one bit per frame).
template <class Mask>
OccPoints stack_frames(const std::vector<OccPoints>& frames, const torch::Tensor& fut2cur, bool temporal_filter) {
  const int64_t S = static_cast<int64_t>(frames.size()), F = S - 1;
  constexpr int64_t nvox = int64_t(kStackX) * kStackY * kStackZ;
  static_assert(nvox % 8 == 0, "the free-word scan reads eight voxels at a time");
  std::vector<uint8_t> sem(static_cast<size_t>(nvox), occ::kFree);
  std::vector<Mask> stamp(static_cast<size_t>(nvox), Mask{0});
  const torch::Tensor f2c = fut2cur.to(torch::kFloat).contiguous();

  for (int64_t t : stack_order(F)) {
    const OccPoints& p = frames[static_cast<size_t>(t)];
    const torch::Tensor idx = stack_indices(p.points, f2c, t);
    const torch::Tensor lab = p.labels.to(torch::kLong).contiguous();
    const int64_t* ip = idx.data_ptr<int64_t>();
    const int64_t* lp = lab.data_ptr<int64_t>();
    const Mask bit = static_cast<Mask>(Mask{1} << t);
    for (int64_t n = 0, N = idx.size(0); n < N; ++n) {
      const int64_t lin = stack_linear(ip + 3 * n);
      if (lin < 0) continue;
      stamp[static_cast<size_t>(lin)] = static_cast<Mask>(stamp[static_cast<size_t>(lin)] | bit);
      sem[static_cast<size_t>(lin)] = static_cast<uint8_t>(lp[n]);
    }
  }
  std::vector<float> pts;
  std::vector<int64_t> labels;
  std::vector<uint8_t> stamps;
  const uint8_t* sp = sem.data();
  for (int64_t w = 0; w < nvox; w += 8) {
    if (all_free(sp + w)) continue;
    for (int64_t lin = w; lin < w + 8; ++lin) {
      if (sp[lin] == occ::kFree) continue;
      const std::array<float, 3> xyz = stack_centre(lin);
      const Mask m = stamp[static_cast<size_t>(lin)];
      if (temporal_filter && !keep_stacked(xyz[0], m & 1u, S > 1 && (m & 2u), S > 2 && (m & 4u))) continue;
      pts.insert(pts.end(), xyz.begin(), xyz.end());
      labels.push_back(sp[lin]);
      for (int64_t t = 0; t < S; ++t) stamps.push_back(static_cast<uint8_t>((m >> t) & 1u));
    }
  }
  return pack_stacked(pts, labels, stamps, S);
}

}  // namespace

torch::Tensor occ_to_tensor(const Occ3DLabels& l) {
  SW_CHECK(static_cast<int64_t>(l.semantics.size()) == occ::kGridVoxels, "occ_to_tensor: ", l.semantics.size(),
           " voxels, expected ", occ::kGridVoxels);
  return torch::from_blob(const_cast<uint8_t*>(l.semantics.data()), {occ::kGridX, occ::kGridY, occ::kGridZ},
                          torch::kUInt8)
      .clone();
}

OccPoints occ_points(const torch::Tensor& semantics) {
  check_grid(semantics, "occ_points");
  const torch::Tensor sem = semantics.contiguous();
  const uint8_t* s = sem.data_ptr<uint8_t>();
  int64_t n = 0;
  for (int64_t v = 0; v < occ::kGridVoxels; ++v) n += s[v] != occ::kFree;
  OccPoints out;
  out.points = torch::empty({n, 3}, torch::kFloat);
  out.labels = torch::empty({n}, torch::kLong);
  float* pp = out.points.data_ptr<float>();
  int64_t* lp = out.labels.data_ptr<int64_t>();
  const OccCentres& c = occ_centres();
  static_assert(occ::kGridZ == 16, "a column is two free words");
  for (int i = 0; i < occ::kGridX; ++i)
    for (int j = 0; j < occ::kGridY; ++j) {
      const uint8_t* col = s + (int64_t(i) * occ::kGridY + j) * occ::kGridZ;
      if (all_free(col) && all_free(col + 8)) continue;
      for (int k = 0; k < occ::kGridZ; ++k) {
        if (col[k] == occ::kFree) continue;
        *pp++ = c.x[static_cast<size_t>(i)];
        *pp++ = c.y[static_cast<size_t>(j)];
        *pp++ = c.z[static_cast<size_t>(k)];
        *lp++ = col[k];
      }
    }
  return out;
}

OccPoints stacked_gt(const std::vector<OccPoints>& frames, const torch::Tensor& fut2cur, bool temporal_filter) {
  const int64_t S = static_cast<int64_t>(frames.size());
  SW_CHECK(S >= 1, "stacked_gt: no frames");
  SW_CHECK(S <= 32, "stacked_gt: at most 32 frames (current + 31 future), got ", S);
  SW_CHECK(fut2cur.dim() == 3 && fut2cur.size(0) == S - 1 && fut2cur.size(1) == 4 && fut2cur.size(2) == 4,
           "stacked_gt: fut2cur must be (", S - 1, ", 4, 4), got ", fut2cur.sizes());
  for (int64_t t = 0; t < S; ++t) {
    const OccPoints& p = frames[static_cast<size_t>(t)];
    SW_CHECK(p.points.defined() && p.points.dim() == 2 && p.points.size(1) == 3 &&
                 p.points.scalar_type() == torch::kFloat && p.labels.defined() &&
                 p.labels.numel() == p.points.size(0),
             "stacked_gt: frame ", t, " is not a single-frame point set (occ_points)");
  }
  return S <= 8 ? stack_frames<uint8_t>(frames, fut2cur, temporal_filter)
                : stack_frames<uint32_t>(frames, fut2cur, temporal_filter);
}

OccPoints stacked_gt(const torch::Tensor& occ, const torch::Tensor& fut2cur, bool temporal_filter) {
  check_stack(occ, fut2cur, "stacked_gt");
  std::vector<OccPoints> frames;
  for (int64_t t = 0; t < occ.size(0); ++t) frames.push_back(occ_points(occ[t]));
  return stacked_gt(frames, fut2cur, temporal_filter);
}

namespace reference {

OccPoints occ_points(const torch::Tensor& semantics) {
  check_grid(semantics, "reference::occ_points");
  torch::Tensor sem = semantics.contiguous();
  torch::Tensor nz = (sem != static_cast<int64_t>(occ::kFree)).nonzero();  // (N, 3) int64, C order
  OccPoints out;
  out.labels = sem.view({-1})
                   .index({(nz.select(1, 0) * occ::kGridY + nz.select(1, 1)) * occ::kGridZ + nz.select(1, 2)})
                   .to(torch::kLong);
  torch::Tensor lo = torch::tensor({-40.f, -40.f, -1.f});
  out.points = (nz.to(torch::kFloat) + 0.5f) * 0.4f + lo;
  return out;
}

OccPoints stacked_gt(const torch::Tensor& occ, const torch::Tensor& fut2cur, bool temporal_filter) {
  check_stack(occ, fut2cur, "reference::stacked_gt");
  const int64_t F = occ.size(0) - 1, S = F + 1;
  const int64_t nvox = int64_t(kStackX) * kStackY * kStackZ;
  std::vector<uint8_t> sem(static_cast<size_t>(nvox), occ::kFree);
  std::vector<uint8_t> stamp(static_cast<size_t>(nvox * S), 0);
  torch::Tensor f2c = fut2cur.to(torch::kFloat).contiguous();

  for (int64_t t : stack_order(F)) {
    OccPoints p = reference::occ_points(occ[t]);
    torch::Tensor idx = stack_indices(p.points, f2c, t);
    torch::Tensor lab = p.labels.to(torch::kUInt8).contiguous();
    const int64_t* ip = idx.data_ptr<int64_t>();
    const uint8_t* lp = lab.data_ptr<uint8_t>();
    for (int64_t n = 0; n < idx.size(0); ++n) {
      const int64_t lin = stack_linear(ip + 3 * n);
      if (lin < 0) continue;
      stamp[static_cast<size_t>(lin * S + t)] = 1;
      sem[static_cast<size_t>(lin)] = lp[n];
    }
  }
  std::vector<float> pts;
  std::vector<int64_t> labels;
  std::vector<uint8_t> stamps;
  for (int64_t lin = 0; lin < nvox; ++lin) {
    if (sem[static_cast<size_t>(lin)] == occ::kFree) continue;
    const std::array<float, 3> xyz = stack_centre(lin);
    const uint8_t* st = &stamp[static_cast<size_t>(lin * S)];
    if (temporal_filter && !keep_stacked(xyz[0], st[0], S > 1 && st[1], S > 2 && st[2])) continue;
    pts.insert(pts.end(), xyz.begin(), xyz.end());
    labels.push_back(sem[static_cast<size_t>(lin)]);
    stamps.insert(stamps.end(), st, st + S);
  }
  return pack_stacked(pts, labels, stamps, S);
}

}  // namespace reference

}  // namespace sw
