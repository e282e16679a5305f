// The synthetic world through the training data path, end to end: a GT voxel of the loaded sample, projected
// with the sample's ego2img (IDA of the augmentation draw . intrinsics . ego -> camera of that image's own ego
// pose), lands on a pixel of the network input whose colour is its class's albedo. This is what a camera-based
// model needs to learn semantics: a wrong resize, crop or flip in the IDA, a camera of another frame or a GT in
// another frame would break it while the geometry-only parts of training would still look fine.
#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "config/config.h"
#include "data/dataset.h"
#include "data/image.h"
#include "io/npz.h"
#include "data/occ_gt.h"
#include "synth/synth_generator.h"
#include "synth/synth_world.h"
#include "test_util.h"

namespace sw {
namespace {

struct MatchCount {
  int tested = 0, matched = 0;
  double rate() const { return tested ? static_cast<double>(matched) / tested : 0.0; }
};

/// For the camera-visible GT voxels of class `cls` (current frame), projected into the images [first, first + 6) of
/// the sample with `ego2img` (T*V, 4, 4): the share whose input pixel has the class's colour. `mirror` replaces the
/// IDA's flip by its opposite (u -> W - u), the error a flip applied to the pixels but not the matrix would make.
MatchCount project_and_match(const LoadedSample& s, const torch::Tensor& points, const torch::Tensor& labels,
                             int cls, int first, bool mirror) {
  MatchCount m;
  const int64_t H = s.images.size(2), W = s.images.size(3);
  auto img = s.images.accessor<float, 4>();
  auto E = s.ego2img.to(torch::kDouble).contiguous();
  auto P = points.accessor<float, 2>();
  auto L = labels.accessor<int64_t, 1>();
  for (int v = first; v < first + 6; ++v) {
    Eigen::Matrix4d e;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) e(r, c) = E[v][r][c].item<double>();
    for (int64_t i = 0; i < points.size(0); ++i) {
      if (L[i] != cls) continue;
      const Eigen::Vector4d h = e * Eigen::Vector4d(P[i][0], P[i][1], P[i][2], 1.0);
      if (h.z() < 1.0 || h.z() > 30.0) continue;
      double u = h.x() / h.z();
      const double vv = h.y() / h.z();
      if (mirror) u = static_cast<double>(W) - u;
      if (u < 0 || vv < 0 || u >= W || vv >= H) continue;
      const int64_t x = static_cast<int64_t>(u), y = static_cast<int64_t>(vv);
      double rgb[3];
      for (int c = 0; c < 3; ++c) rgb[c] = (img[v][c][y][x] * kImageStdRGB[c] + kImageMeanRGB[c]) / 255.0;
      if (std::max({rgb[0], rgb[1], rgb[2]}) < 0.02) continue;  // zero fill (outside the resized image)
      ++m.tested;
      m.matched += synth::nearest_albedo_class(synth::Vec3(rgb[0], rgb[1], rgb[2])) == cls;
    }
  }
  return m;
}

class SynthAlignment : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    synth::SynthOptions o;
    o.out = dir_->path.string();
    o.scenes = 1;
    o.samples_per_scene = 14;  // 2 temporal samples (4 past + current + 6 future, with the boundary rule)
    o.width = 352;             // the demo's camera size
    o.height = 198;
    o.seed = 3;
    o.threads = 2;
    o.val_scenes = 0;
    synth::generate(o);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static test::TempDir* dir_;

  /// The tiny config's data path on this dataset; `resize_lim` empty = the config's range.
  static std::shared_ptr<const OccDataset> dataset(bool train, std::vector<double> resize_lim = {}) {
    Config c = load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml",
                           {"data.dataroot=" + dir_->path.string(), "data.cache_index=false",
                            "data.augment.photometric=false"});
    if (!resize_lim.empty()) c.data.augment.resize_lim = resize_lim;
    TemporalOptions t;
    t.num_frames = static_cast<int>(c.model.num_frames);
    t.num_future = static_cast<int>(c.model.num_future_frames());
    return std::make_shared<const OccDataset>(load_tables(c.data), c.data, t, "all", train);
  }
};
test::TempDir* SynthAlignment::dir_ = nullptr;

TEST_F(SynthAlignment, GtVoxelsProjectOntoInputPixelsOfTheirClass) {
  for (bool train : {false, true}) {
    auto ds = dataset(train);
    ASSERT_GE(ds->size(), 1u);
    int flipped = 0;
    for (uint64_t seed = 1; seed <= 8; ++seed) {
      LoadedSample s = ds->get(0, seed);
      ASSERT_TRUE(s.occ.defined());
      flipped += s.aug.flip;
      // camera-visible voxels of the current frame (the Occ3D mask of the same file)
      const std::string npz = occ_path(dir_->path.string() + "/gts", s.scene, s.token);
      NpyArray mask = read_npy_member(npz, "mask_camera");
      auto sem = s.occ[0].clone();
      auto vis = torch::from_blob(mask.data.data(), {200, 200, 16}, torch::kUInt8).clone();
      sem.masked_fill_(vis.eq(0), 17);
      OccPoints gt = occ_points(sem);
      for (int cls : {4, 11, 15, 16}) {
        const MatchCount cur = project_and_match(s, gt.points, gt.labels, cls, 0, false);
        const MatchCount bad = project_and_match(s, gt.points, gt.labels, cls, 0, true);
        SCOPED_TRACE("train " + std::to_string(train) + " seed " + std::to_string(seed) + " class " +
                     std::to_string(cls) + " flip " + std::to_string(s.aug.flip));
        if (seed <= 2)
          std::printf("train %d seed %llu flip %d class %2d: %4d voxels, %.3f match (mirrored IDA: %.3f of %d)\n", train,
                    static_cast<unsigned long long>(seed), s.aug.flip, cls, cur.tested, cur.rate(), bad.rate(),
                    bad.tested);
        EXPECT_GT(cur.tested, 30);
        EXPECT_GT(cur.rate(), 0.55);
        // a mirrored image must match clearly worse where the class is not left-right symmetric around the ego:
        // cars and trees are; the road and the building rows on both sides of the street are not enough
        if (cls == 4 || cls == 16) EXPECT_LT(bad.rate(), cur.rate() - 0.2);
        // static classes also land on their colour in the past frames' images (their own ego poses)
        if (cls == 15 || cls == 16) {
          const MatchCount past = project_and_match(s, gt.points, gt.labels, cls, 6, false);
          EXPECT_GT(past.tested, 30);
          EXPECT_GT(past.rate(), 0.5) << "frame c-1";
        }
      }
    }
    if (train) {  // both flipped and unflipped draws are exercised
      EXPECT_GT(flipped, 0);
      EXPECT_LT(flipped, 8);
    }
  }
}

}  // namespace
}  // namespace sw
