// Occupancy GT point sets (see occ_gt.h).
#include "data/occ_gt.h"

#include "core/error.h"

namespace sw {

torch::Tensor occ_to_tensor(const Occ3DLabels& l) {
  SW_CHECK(static_cast<int64_t>(l.semantics.size()) == kOccVoxels, "occ_to_tensor: ", l.semantics.size(),
           " voxels, expected ", kOccVoxels);
  return torch::from_blob(const_cast<uint8_t*>(l.semantics.data()), {kOccX, kOccY, kOccZ}, torch::kUInt8).clone();
}

OccPoints occ_points(const torch::Tensor& semantics) {
  SW_CHECK(semantics.dim() == 3 && semantics.size(0) == kOccX && semantics.size(1) == kOccY &&
               semantics.size(2) == kOccZ && semantics.scalar_type() == torch::kUInt8,
           "occ_points: expected a (200, 200, 16) uint8 grid, got ", semantics.sizes(), " ", semantics.dtype());
  torch::Tensor sem = semantics.contiguous();
  torch::Tensor nz = (sem != static_cast<int64_t>(kOccFree)).nonzero();  // (N, 3) int64, C order
  OccPoints out;
  out.labels = sem.view({-1}).index({(nz.select(1, 0) * kOccY + nz.select(1, 1)) * kOccZ + nz.select(1, 2)})
                   .to(torch::kLong);
  torch::Tensor lo = torch::tensor({-40.f, -40.f, -1.f});
  out.points = (nz.to(torch::kFloat) + 0.5f) * 0.4f + lo;
  return out;
}

OccPoints stacked_gt(const torch::Tensor& occ, const torch::Tensor& fut2cur, bool temporal_filter) {
  SW_CHECK(occ.dim() == 4 && occ.size(1) == kOccX && occ.size(2) == kOccY && occ.size(3) == kOccZ &&
               occ.scalar_type() == torch::kUInt8,
           "stacked_gt: occ must be (F+1, 200, 200, 16) uint8, got ", occ.sizes());
  const int64_t F = occ.size(0) - 1;
  SW_CHECK(fut2cur.dim() == 3 && fut2cur.size(0) == F && fut2cur.size(1) == 4 && fut2cur.size(2) == 4,
           "stacked_gt: fut2cur must be (", F, ", 4, 4), got ", fut2cur.sizes());
  const int64_t S = F + 1;
  const int64_t nvox = int64_t(kStackX) * kStackY * kStackZ;
  std::vector<uint8_t> sem(static_cast<size_t>(nvox), kOccFree);
  std::vector<uint8_t> stamp(static_cast<size_t>(nvox * S), 0);
  const torch::Tensor lo = torch::tensor({-80.f, -60.f, -3.f});
  torch::Tensor f2c = fut2cur.to(torch::kFloat).contiguous();

  std::vector<int64_t> order = {0};
  for (int64_t t = F; t >= 1; --t) order.push_back(t);
  for (int64_t t : order) {
    OccPoints p = occ_points(occ[t]);
    torch::Tensor q = p.points;
    if (t > 0) {
      torch::Tensor T = f2c[t - 1];
      q = torch::matmul(q, T.slice(0, 0, 3).slice(1, 0, 3).t()) + T.slice(0, 0, 3).select(1, 3);
    }
    // torch '//' (floor division) in float32, as the reference
    torch::Tensor idx = torch::div(q - lo, 0.4, "floor").to(torch::kLong).contiguous();
    torch::Tensor lab = p.labels.to(torch::kUInt8).contiguous();
    const int64_t* ip = idx.data_ptr<int64_t>();
    const uint8_t* lp = lab.data_ptr<uint8_t>();
    for (int64_t n = 0; n < idx.size(0); ++n) {
      int64_t a = ip[3 * n], b = ip[3 * n + 1], c = ip[3 * n + 2];
      if (a < 0 || a >= kStackX || b < 0 || b >= kStackY || c < 0 || c >= kStackZ) continue;
      int64_t lin = (a * kStackY + b) * kStackZ + c;
      stamp[static_cast<size_t>(lin * S + t)] = 1;
      sem[static_cast<size_t>(lin)] = lp[n];
    }
  }
  std::vector<int64_t> keep;
  std::vector<float> pts;
  std::vector<int64_t> labels;
  std::vector<uint8_t> stamps;
  for (int64_t lin = 0; lin < nvox; ++lin) {
    if (sem[static_cast<size_t>(lin)] == kOccFree) continue;
    int64_t a = lin / (int64_t(kStackY) * kStackZ), b = (lin / kStackZ) % kStackY, c = lin % kStackZ;
    float x = (static_cast<float>(a) + 0.5f) * 0.4f - 80.f;
    float y = (static_cast<float>(b) + 0.5f) * 0.4f - 60.f;
    float z = (static_cast<float>(c) + 0.5f) * 0.4f - 3.f;
    const uint8_t* st = &stamp[static_cast<size_t>(lin * S)];
    if (temporal_filter) {
      bool s0 = st[0], s1 = S > 1 && st[1], s2 = S > 2 && st[2];
      if (!(s0 || x > 40.f || (x > 35.f && s2) || (x > 30.f && s1))) continue;
    }
    pts.insert(pts.end(), {x, y, z});
    labels.push_back(sem[static_cast<size_t>(lin)]);
    stamps.insert(stamps.end(), st, st + S);
  }
  const int64_t N = static_cast<int64_t>(labels.size());
  OccPoints out;
  out.points = torch::from_blob(pts.data(), {N, 3}, torch::kFloat).clone();
  out.labels = torch::from_blob(labels.data(), {N}, torch::kLong).clone();
  out.stamps = torch::from_blob(stamps.data(), {N, S}, torch::kUInt8).clone();
  return out;
}

}  // namespace sw
