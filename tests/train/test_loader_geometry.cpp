// The network's view of the world as the loader builds it: every GT voxel of the current frame, projected with the
// loader's ego2img into the augmented input of every camera and frame (random resize, crop and flip of training, and
// the test transform), must land on a pixel of its own class in the per-pixel semantic map that `sparseworld synth`
// wrote for the source image, augmented the same way (train/backbone_pretrain.h: augmented_label_grid). This is the
// link between the matrices and the pixels that the model's sampling relies on; a wrong flip, crop or frame order
// would let the network train on features of the wrong place.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <array>
#include <map>

#include "data/dataset.h"
#include "data/nuscenes_tables.h"
#include "synth/synth_generator.h"
#include "test_util.h"
#include "train/backbone_pretrain.h"

namespace {

namespace fs = std::filesystem;

struct Projection {
  int tested = 0, matched = 0;
  double share() const { return tested ? static_cast<double>(matched) / tested : 0.0; }
};

// Projects the static GT voxels (driveable surface 11, sidewalk 13, terrain 14, manmade 15, vegetation 16) of the
// current frame into the image of the sample whose ego2img is `m`, against the augmented semantic map `labels`.
void project(const sw::LoadedSample& s, const torch::Tensor& m, const std::vector<uint8_t>& labels,
             std::map<int, Projection>* out) {
  const auto occ = s.occ[0].contiguous();
  const auto* g = occ.data_ptr<uint8_t>();
  const auto a = m.to(torch::kFloat64).contiguous();
  const double* e = a.data_ptr<double>();
  const int W = s.aug.out_w, H = s.aug.out_h;
  for (int x = 0; x < 200; ++x)
    for (int y = 0; y < 200; ++y)
      for (int z = 0; z < 16; ++z) {
        const int cls = g[(x * 200 + y) * 16 + z];
        if (cls != 11 && cls != 13 && cls != 14 && cls != 15 && cls != 16) continue;
        const double p[4] = {-40 + 0.4 * (x + 0.5), -40 + 0.4 * (y + 0.5), -1 + 0.4 * (z + 0.5), 1};
        const double px = p[0], py = p[1];
        if (px * px + py * py > 25.0 * 25.0) continue;  // near voxels: far ones are mostly hidden or sub-pixel
        double h[3];
        for (int r = 0; r < 3; ++r) h[r] = e[r * 4] * p[0] + e[r * 4 + 1] * p[1] + e[r * 4 + 2] * p[2] + e[r * 4 + 3];
        if (h[2] < 1.0) continue;
        const double u = h[0] / h[2], v = h[1] / h[2];
        if (u < 1 || v < 1 || u >= W - 1 || v >= H - 1) continue;
        const uint8_t got = labels[static_cast<size_t>(static_cast<int>(v)) * W + static_cast<size_t>(static_cast<int>(u))];
        if (got == 255) continue;  // zero fill
        Projection& pr = (*out)[cls];
        ++pr.tested;
        pr.matched += got == cls;
      }
}

class LoaderGeometry : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new sw::test::TempDir();
    sw::synth::SynthOptions o;
    o.out = dir_->path.string();
    o.scenes = 1;
    o.samples_per_scene = 14;
    o.val_scenes = 0;
    o.width = 352;
    o.height = 198;
    o.seed = 3;
    o.threads = 2;
    sw::synth::generate(o);
  }
  static void TearDownTestSuite() { delete dir_; }

  static sw::DataConfig config() {
    sw::DataConfig c;
    c.dataroot = dir_->path.string();
    c.version = "v1.0-synth";
    c.source_size = {198, 352};
    c.input_size = {96, 256};
    c.augment.resize_lim = {0.38, 0.55};
    c.augment.rand_flip = true;
    c.augment.photometric = false;
    return c;
  }

  /// Shares of matching projections per class over all images of `draws` samples, and the same against the
  /// semantic maps mirrored the other way than the images (the control: must be clearly worse where the scene is not
  /// left-right symmetric).
  static void measure(bool train, int draws, std::map<int, Projection>* right, std::map<int, Projection>* wrong,
                      int* flipped) {
    const sw::DataConfig cfg = config();
    sw::TemporalOptions temporal;
    temporal.num_frames = 3;
    temporal.num_future = 6;
    sw::OccDataset ds(sw::load_tables(cfg), cfg, temporal, "all", train);
    ASSERT_GT(ds.size(), 0u);
    for (int d = 0; d < draws; ++d) {
      const sw::LoadedSample s = ds.get(static_cast<size_t>(d) % ds.size(), 100 + static_cast<uint64_t>(d));
      *flipped += s.aug.flip;
      const int64_t n = s.images.size(0);
      for (int64_t i = 0; i < n; ++i) {
        const sw::SemanticMap map =
            sw::read_semantic_map((fs::path(cfg.dataroot) / sw::synth::semantic_map_filename(
                                       fs::relative(s.image_paths[static_cast<size_t>(i)], cfg.dataroot).string()))
                                      .string());
        const auto labels = sw::augmented_label_grid(map, s.aug, s.aug.out_h, s.aug.out_w);
        project(s, s.ego2img[i], labels, right);
        sw::ImageAug mirrored = s.aug;  // the control: the image flipped where the matrices are not (or back)
        mirrored.flip = !mirrored.flip;
        project(s, s.ego2img[i], sw::augmented_label_grid(map, mirrored, s.aug.out_h, s.aug.out_w), wrong);
      }
    }
  }

  static sw::test::TempDir* dir_;
};
sw::test::TempDir* LoaderGeometry::dir_ = nullptr;

TEST_F(LoaderGeometry, GtVoxelsLandOnPixelsOfTheirClassInEveryAugmentedImage) {
  for (bool train : {true, false}) {
    std::map<int, Projection> right, wrong;
    int flipped = 0;
    measure(train, train ? 6 : 2, &right, &wrong, &flipped);
    if (train) EXPECT_GT(flipped, 0) << "no training draw was flipped: the flip is not tested";
    // driveable surface and buildings are seen from the street; terrain mostly lies behind the buildings and parked
    // cars that hide it (it lands on their pixels), so it is printed, not asserted
    for (int cls : {11, 14, 15}) {
      std::printf("%s class %d: %d projections, %.3f on their class (mirrored map: %.3f)\n", train ? "train" : "test",
                  cls, right[cls].tested, right[cls].share(), wrong[cls].share());
      if (cls == 14) continue;
      SCOPED_TRACE((train ? "train, class " : "test, class ") + std::to_string(cls));
      EXPECT_GT(right[cls].tested, 2000);
      EXPECT_GT(right[cls].share(), cls == 15 ? 0.9 : 0.65) << right[cls].matched << " of " << right[cls].tested;
      EXPECT_LT(wrong[cls].share(), right[cls].share() - (cls == 15 ? 0.3 : 0.1));
    }
  }
}

}  // namespace
