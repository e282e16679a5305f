// `sparseworld pretrain-backbone`: the synthetic world's per-pixel semantic maps, the label grid of an augmented
// image (hand-computed), and a short training run whose weights model.backbone.pretrained loads.
#include <torch/torch.h>

#include <filesystem>

#include "config/config.h"
#include "core/error.h"
#include "data/dataset.h"
#include "data/image.h"
#include "io/files.h"
#include "io/jpeg.h"
#include "io/npz.h"
#include "synth/synth_generator.h"
#include "synth/synth_io.h"
#include "synth/synth_world.h"
#include "test_util.h"
#include "train/backbone_pretrain.h"
#include "train/checkpoint.h"
#include "train/pretrained_backbone.h"
#include "train_fixtures.h"

namespace fs = std::filesystem;

namespace sw {
namespace {

Config pretrain_config(const std::string& root) {
  std::vector<std::string> o = test::micro_model_overrides();
  o.push_back("data.dataroot=" + root);
  return load_config({std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml"}, o);
}

SemanticMap grid_map() {  // 4 rows x 6 columns, label 3 y + x (0..14)
  SemanticMap m;
  m.height = 4;
  m.width = 6;
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 6; ++x) m.labels.push_back(uint8_t(3 * y + x));
  return m;
}

ImageAug draw(int out_h, int out_w, int resize_w, int resize_h, int crop_x, int crop_y, bool flip) {
  ImageAug a;
  a.out_h = out_h;
  a.out_w = out_w;
  a.resize_w = resize_w;
  a.resize_h = resize_h;
  a.crop_x = crop_x;
  a.crop_y = crop_y;
  a.flip = flip;
  return a;
}

TEST(BackbonePretrain, LabelGridMapsCellCentresBackThroughResizeCropAndFlip) {
  const SemanticMap m = grid_map();
  // a 4 x 6 input, a 2 x 3 grid (cells of 2 x 2 pixels), the 6 x 4 map resized to 12 x 8 (scale 2), crop (2, 4):
  // cell centres v = 1, 3 (+4 = 5, 7 -> map rows 2, 3), u = 1, 3, 5 (+2 = 3, 5, 7 -> map columns 1, 2, 3)
  EXPECT_EQ(augmented_label_grid(m, draw(4, 6, 12, 8, 2, 4, false), 2, 3), (std::vector<uint8_t>{7, 8, 9, 10, 11, 12}));
  // flipped: the input column u comes from out_w - u = 5, 3, 1 (+2 = 7, 5, 3 -> columns 3, 2, 1)
  EXPECT_EQ(augmented_label_grid(m, draw(4, 6, 12, 8, 2, 4, true), 2, 3), (std::vector<uint8_t>{9, 8, 7, 12, 11, 10}));
  // a crop above the resized image (crop_y = -2, zero fill): the first row of cells (v = 1 - 2 < 0) is ignored,
  // the second samples map row int(1 / 2) = 0; crop_x = 4: u + 4 = 5, 7, 9 -> columns 2, 3, 4
  EXPECT_EQ(augmented_label_grid(m, draw(4, 6, 12, 8, 4, -2, false), 2, 3),
            (std::vector<uint8_t>{255, 255, 255, 2, 3, 4}));
  // a resize that does not cover the input (6 x 4 kept at its size, 8 x 6 input): cells beyond column 6 / row 4
  // are ignored; a 1:1 grid reads the map itself
  const auto g = augmented_label_grid(m, draw(6, 8, 6, 4, 0, 0, false), 6, 8);
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 8; ++x)
      EXPECT_EQ(g[size_t(y * 8 + x)], (y < 4 && x < 6) ? 3 * y + x : 255) << y << "," << x;
}

TEST(BackbonePretrain, SynthSemanticMapsAreTheClassesOfTheImagePixels) {
  const std::string& root = test::small_synth_dataset();
  const Config cfg = pretrain_config(root);
  const auto tables = load_tables(cfg.data);
  int tested = 0, matched = 0, matched_shifted = 0;
  for (const char* ch : {"CAM_FRONT", "CAM_BACK_LEFT"}) {
    const NuSampleData& sd = tables->key_frame(tables->scenes[0].samples[3], ch);
    const SemanticMap map = read_semantic_map(semantic_map_path(root, sd.filename));
    const std::string jpg = (fs::path(root) / sd.filename).string();
    const JpegRows img = decode_jpeg(read_file_bytes(jpg), jpg);
    const int w = img.width, h = img.height;
    const std::vector<uint8_t>& rgb = img.data;
    ASSERT_EQ(map.width, w);
    ASSERT_EQ(map.height, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const uint8_t* p = &rgb[(size_t(y) * w + x) * 3];
        const int cls = synth::nearest_albedo_class(synth::Vec3(p[0] / 255.0, p[1] / 255.0, p[2] / 255.0));
        const int label = map.labels[size_t(y) * w + x];
        if (label == 17) continue;  // sky: no albedo
        ++tested;
        matched += cls == label;
        matched_shifted += cls == map.labels[size_t(std::min(h - 1, y + h / 4)) * w + (x + w / 3) % w];
      }
  }
  ASSERT_GT(tested, 2000);
  // the colour reader is noisy (shading, texture, haze: 0.6-0.9 per class in SynthAlignment); a map shifted by a
  // quarter of the height and a third of the width agrees far less
  EXPECT_GT(double(matched) / tested, 0.6) << matched << " / " << tested;
  EXPECT_LT(double(matched_shifted) / tested, double(matched) / tested - 0.15) << matched_shifted << " / " << tested;
}

TEST(BackbonePretrain, ABadSemanticMapIsAnErrorNamingTheFile) {
  test::TempDir d;
  const std::string missing = (d / "none.npz");
  EXPECT_NE(test::error_of<DataError>([&] { read_semantic_map(missing); }).find("none.npz"), std::string::npos);
  std::vector<uint8_t> three_d(2 * 2 * 2, 0), bad_label = {0, 1, 18, 2};
  write_file_bytes((d / "3d.npz"), synth::npz_bytes({{"semantics", {2, 2, 2}, &three_d}}));
  const std::string e3 = test::error_of<DataError>([&] { read_semantic_map((d / "3d.npz")); });
  EXPECT_NE(e3.find("3d.npz"), std::string::npos) << e3;
  EXPECT_NE(e3.find("(2, 2, 2)"), std::string::npos) << e3;
  write_file_bytes((d / "lab.npz"), synth::npz_bytes({{"semantics", {2, 2}, &bad_label}}));
  const std::string el = test::error_of<DataError>([&] { read_semantic_map((d / "lab.npz")); });
  EXPECT_NE(el.find("label 18"), std::string::npos) << el;
  write_file_bytes((d / "other.npz"), synth::npz_bytes({{"classes", {2, 2}, &bad_label}}));
  EXPECT_NE(test::error_of<DataError>([&] { read_semantic_map((d / "other.npz")); }).find("semantics"),
            std::string::npos);
}

TEST(BackbonePretrain, LearnsThePixelClassesAndWritesWeightsThatTrainingLoads) {
  const std::string& root = test::small_synth_dataset();
  test::TempDir d;
  Config cfg = pretrain_config(root);
  BackbonePretrainOptions o;
  o.out = (d / "backbone.pt");
  o.steps = 40;
  o.batch = 6;
  o.log_every = 10;
  o.eval_images = 24;
  const BackbonePretrainReport r = pretrain_backbone(cfg, o);
  EXPECT_EQ(r.steps, 40);
  EXPECT_EQ(r.train_images, 14 * 6);  // scene 1 only: scene 2 is the val split
  EXPECT_EQ(r.val_images, 14 * 6);
  EXPECT_LT(r.last_loss, 0.6 * r.first_loss) << r.json();
  // held-out images: better than answering the most frequent class everywhere
  EXPECT_GT(r.val_pixel_accuracy, r.val_majority_share + 0.05) << r.json();
  ASSERT_EQ(r.val_class_iou.size(), 18u);

  // the checkpoint holds a whole ResNet-18 that model.backbone.pretrained loads, and nothing loads it by accident
  CheckpointReader ck(o.out);
  EXPECT_EQ(ck.text("meta/kind"), "backbone_pretrain");
  torch::manual_seed(5);
  ResNet fresh(ResNetOptions().depth(18).frozen_stages(-1).norm_eval(false));
  const torch::Tensor before = fresh->named_parameters()["layer1.0.conv1.weight"].detach().clone();
  const PretrainedBackboneReport lr = load_pretrained_backbone(*fresh, o.out);
  EXPECT_EQ(lr.format, "checkpoint");
  EXPECT_EQ(lr.loaded, int64_t(fresh->named_parameters().size() + fresh->named_buffers().size()));
  const torch::Tensor after = fresh->named_parameters()["layer1.0.conv1.weight"];
  EXPECT_TRUE(torch::equal(after, ck.tensor("model/img_backbone.layer1.0.conv1.weight")));
  EXPECT_FALSE(torch::equal(after, before));
}

TEST(BackbonePretrain, JittersByDefaultWhateverTheConfigSaysAndNotWithNoPhotometric) {
  const std::string& root = test::small_synth_dataset();
  test::TempDir d;
  Config cfg = pretrain_config(root);
  ASSERT_FALSE(cfg.data.augment.photometric);  // configs/tiny.yaml trains the world model without the jitter
  auto first_loss = [&](bool photometric, bool config_photometric) {
    Config c = cfg;
    c.data.augment.photometric = config_photometric;
    BackbonePretrainOptions o;
    o.out = d / "b.pt";
    o.steps = 1;
    o.batch = 4;
    o.log_every = 1;
    o.eval_images = 0;
    o.photometric = photometric;
    return pretrain_backbone(c, o).first_loss;
  };
  const double jitter = first_loss(true, false), plain = first_loss(false, false);
  EXPECT_NE(jitter, plain);                   // the same draw of images and crops, different pixels
  EXPECT_EQ(first_loss(true, true), jitter);  // data.augment.photometric does not decide it
  EXPECT_EQ(first_loss(false, true), plain);
}

TEST(BackbonePretrain, ADatasetWithoutSemanticMapsIsAnErrorThatSaysWhatToDo) {
  test::TempDir d;
  synth::SynthOptions s;
  s.out = (d / "nomaps");
  s.scenes = 1;
  s.samples_per_scene = 2;
  s.width = 96;
  s.height = 54;
  s.threads = 2;
  s.semantic_maps = false;
  synth::generate(s);
  EXPECT_FALSE(fs::exists(fs::path(s.out) / "semantic"));
  Config cfg = pretrain_config(s.out);
  cfg.data.train_split = "all";
  BackbonePretrainOptions o;
  o.out = (d / "b.pt");
  const std::string e = test::error_of<DataError>([&] { pretrain_backbone(cfg, o); });
  EXPECT_NE(e.find("no semantic map"), std::string::npos) << e;
  EXPECT_NE(e.find("model.backbone.pretrained"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(o.out));
}

}  // namespace
}  // namespace sw
