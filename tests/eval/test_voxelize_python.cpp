// voxelize_occupancy against a line-by-line Python transcription of the reference OPUSHead.get_occ (SparseWorld
// variant with the manmade/vegetation spread suppression), run with the Debian python3 + torch; torch_scatter's
// scatter_max is replaced by torch.unique + scatter_reduce('amax'), which gives the same per-voxel maxima.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <fstream>

#include "eval/voxelize.h"
#include "test_util.h"

namespace {

const char* kReference = R"PY(
import sys, numpy as np, torch
import torch.nn.functional as F
d = sys.argv[1]; Q, R, C = [int(x) for x in sys.argv[2:5]]; padding = sys.argv[5] == '1'
half = float(sys.argv[6])  # x/y half extent (m); the reference uses 40
cls_scores = torch.from_numpy(np.fromfile(d + '/logits.bin', dtype=np.float32).reshape(1, Q, R, C)).sigmoid()
refine_pts = torch.from_numpy(np.fromfile(d + '/pts.bin', dtype=np.float32).reshape(1, Q, R, 3))
pc_range = torch.tensor([-half, -half, -1.0, half, half, 5.4])
voxel_size = torch.tensor([0.4, 0.4, 0.4])
voxel_num = torch.tensor([int(round(2 * half / 0.4)), int(round(2 * half / 0.4)), 16])
score_thr = torch.tensor([0.35] * 15 + [0.25, 0.30])
thre1 = thre2 = 0.1
def decode_points(points, pc_range):
    points = points.clone()
    points[..., 0:1] = points[..., 0:1] * (pc_range[3] - pc_range[0]) + pc_range[0]
    points[..., 1:2] = points[..., 1:2] * (pc_range[4] - pc_range[1]) + pc_range[1]
    points[..., 2:3] = points[..., 2:3] * (pc_range[5] - pc_range[2]) + pc_range[2]
    return points
mask = cls_scores.argmax(-1) == 15
dis = torch.norm(refine_pts - torch.mean(refine_pts, dim=2, keepdim=True), dim=-1)
cls_scores[mask] = cls_scores[mask] * torch.clamp(thre1 / dis[mask], max=1)[:, None]
mask = cls_scores.argmax(-1) == 16
dis = torch.norm(refine_pts - torch.mean(refine_pts, dim=2, keepdim=True), dim=-1)
cls_scores[mask] = cls_scores[mask] * torch.clamp(thre2 / dis[mask], max=1)[:, None]
refine_pts, cls_scores = refine_pts[0], cls_scores[0]
refine_pts = decode_points(refine_pts, pc_range)
centers = refine_pts.mean(dim=1, keepdim=True)
ctr_dists = torch.norm(refine_pts - centers, dim=-1)
mask_dist = ctr_dists < 3.0
max_score, index = cls_scores.max(-1)
mask_score = (cls_scores.max(-1)[0] > score_thr[index])
mask = mask_dist & mask_score
refine_pts = refine_pts[mask]
cls_scores = cls_scores[mask]
index = ((refine_pts - pc_range[:3]) // voxel_size).long()
mask = torch.logical_and(index >= 0, index < voxel_num).all(-1)
voxels, unq_inv = torch.unique(index[mask], return_inverse=True, dim=0)
scores = torch.zeros(voxels.shape[0], C).scatter_reduce(0, unq_inv[:, None].expand(-1, C), cls_scores[mask],
                                                        'amax', include_self=False)
occ = scores.new_zeros(voxel_num.tolist() + [C])
occ[voxels[:, 0], voxels[:, 1], voxels[:, 2]] = scores
occ = occ.permute(3, 0, 1, 2).unsqueeze(0)
if padding:
    dilated_occ = F.max_pool3d(occ, 3, stride=1, padding=1)
    eroded_occ = -F.max_pool3d(-dilated_occ, 3, stride=1, padding=1)
    max_score, index = occ.max(1)
    original_mask = (max_score > score_thr[index])
    original_mask = original_mask.expand_as(eroded_occ)
    eroded_occ[original_mask] = occ[original_mask]
else:
    eroded_occ = occ
eroded_occ = eroded_occ.squeeze(0).permute(1, 2, 3, 0)
voxels = torch.nonzero((eroded_occ > score_thr).any(dim=-1))
occ_pred = torch.ones(voxel_num.tolist(), dtype=torch.long) * 17
occ_pred[voxels[:, 0], voxels[:, 1], voxels[:, 2]] = eroded_occ[voxels[:, 0], voxels[:, 1], voxels[:, 2], :].argmax(-1)
occ_pred.numpy().astype(np.uint8).tofile(d + '/out.bin')
)PY";

void write_raw(const std::string& path, const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  std::ofstream(path, std::ios::binary).write(static_cast<const char*>(c.data_ptr()), c.numel() * c.element_size());
}

TEST(VoxelizePython, MatchesReferenceTranscription) {
  const std::string py = sw::test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no python3 with torch + numpy";
  sw::test::TempDir dir;
  sw::test::write_file(dir / "ref.py", kReference);
  torch::manual_seed(7);
  // x/y range +-20 m instead of +-40 m (100 x 100 x 16 voxels, 0.4 m) keeps the test fast on 2 cores; voxel size,
  // z range, thresholds and every rule are the reference's
  const int64_t q = 300, r = 48, c = 17;
  const double half = 20;
  // query centres over the grid (some outside it), points spread ~N(0, 2 m) around them (normalised units per
  // axis), so that the distance filter, the spread suppression and the out-of-range drop all trigger
  torch::Tensor ctr = torch::rand({q, 1, 3}) * 1.2 - 0.1;
  torch::Tensor spread = torch::tensor({2.0f / 40, 2.0f / 40, 1.0f / 6.4f}).view({1, 1, 3});
  torch::Tensor pts = ctr + torch::randn({q, r, 3}) * spread * torch::rand({q, 1, 1}) * 2;
  // logits: one dominant class per query (manmade / vegetation often), noise elsewhere
  torch::Tensor logits = torch::randn({q, r, c}) * 1.5 - 2.0;
  torch::Tensor cls = torch::randint(0, c, {q});
  cls.narrow(0, 0, q / 3).fill_(15);
  cls.narrow(0, q / 3, q / 6).fill_(16);
  logits.scatter_add_(2, cls.view({q, 1, 1}).expand({q, r, 1}), torch::rand({q, r, 1}) * 4);
  write_raw(dir / "logits.bin", logits);
  write_raw(dir / "pts.bin", pts);
  for (bool padding : {true, false}) {
    auto res = sw::test::run(py + " " + (dir / "ref.py") + " " + dir.path.string() + " 300 48 17 " +
                             (padding ? "1" : "0") + " 20");
    ASSERT_EQ(res.code, 0) << res.output;
    const std::string ref = sw::test::read_file(dir / "out.bin");
    ASSERT_EQ(ref.size(), 160000u);
    sw::VoxelizeOptions o;
    o.pc_range = {-half, -half, -1, half, half, 5.4};
    o.padding = padding;
    torch::Tensor ours = sw::voxelize_occupancy(logits, pts, o).contiguous();
    torch::Tensor theirs =
        torch::from_blob(const_cast<char*>(ref.data()), {100, 100, 16}, torch::kUInt8).clone();
    const int64_t occupied = (theirs != 17).sum().item<int64_t>();
    EXPECT_GT(occupied, 500) << "test input too sparse to be meaningful";
    EXPECT_EQ((ours != theirs).sum().item<int64_t>(), 0) << "padding=" << padding << ", reference occupied "
                                                        << occupied;
  }
}

}  // namespace
