// `sparseworld pretrain-backbone`: the synthetic world's per-pixel semantic and depth maps, the label grid of an
// augmented image (hand-computed), the depth bins, and short training runs whose weights model.backbone.pretrained
// loads.
#include <torch/torch.h>

#include <cmath>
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

/// A 40-step run on the small synthetic dataset, 24 held-out images scored at the end.
BackbonePretrainOptions short_run(const std::string& out, double depth_weight) {
  BackbonePretrainOptions o;
  o.out = out;
  o.steps = 40;
  o.batch = 6;
  o.log_every = 10;
  o.eval_images = 24;
  o.depth_weight = depth_weight;
  return o;
}

/// A one-scene world of two 96 x 54 key frames in `out`, every scene in the training split.
Config two_frame_world(const std::string& out, bool semantic_maps) {
  synth::SynthOptions s;
  s.out = out;
  s.scenes = 1;
  s.samples_per_scene = 2;
  s.width = 96;
  s.height = 54;
  s.threads = 2;
  s.semantic_maps = semantic_maps;
  synth::generate(s);
  Config cfg = pretrain_config(out);
  cfg.data.train_split = "all";
  return cfg;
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

TEST(BackbonePretrain, DepthGridUsesTheLabelGridsPixels) {
  SemanticMap m = grid_map();
  for (uint8_t l : m.labels) m.depth_dm.push_back(uint16_t(100 + l));
  for (const ImageAug& a :
       {draw(4, 6, 12, 8, 2, 4, false), draw(4, 6, 12, 8, 2, 4, true), draw(4, 6, 12, 8, 4, -2, false)}) {
    const auto labels = augmented_label_grid(m, a, 2, 3);
    const auto depth = augmented_depth_grid(m, a, 2, 3);
    ASSERT_EQ(depth.size(), labels.size());
    for (size_t k = 0; k < labels.size(); ++k) EXPECT_EQ(depth[k], labels[k] == 255 ? 0 : 100 + labels[k]) << k;
  }
  m.depth_dm.clear();
  EXPECT_THROW(augmented_depth_grid(m, draw(4, 6, 12, 8, 2, 4, false), 2, 3), Error);
}

TEST(BackbonePretrain, DepthBinsAreLogSpacedFromOneToEightyMetres) {
  // bin k covers [80^(k/48), 80^((k+1)/48)) m: 9 m -> 48 ln 9 / ln 80 = 24.07 -> 24; 1.5 m -> 4.44 -> 4
  EXPECT_EQ(depth_bin(9.0), 24);
  EXPECT_EQ(depth_bin(1.5), 4);
  EXPECT_EQ(depth_bin(1.0), 0);
  EXPECT_EQ(depth_bin(0.3), 0);    // nearer than the range: the first bin
  EXPECT_EQ(depth_bin(79.9), 47);
  EXPECT_EQ(depth_bin(500.0), 47);  // beyond: the last
  for (int k = 0; k < kPretrainDepthBins; ++k) {
    EXPECT_EQ(depth_bin(depth_bin_centre(k)), k);
    EXPECT_NEAR(depth_bin_centre(k), std::pow(80.0, (k + 0.5) / 48.0), 1e-9);
  }
}

TEST(BackbonePretrain, SynthDepthMapsPutEachPixelOnASurfaceOfItsClass) {
  // pixel (u, v) at depth z -> camera point z K^-1 (u + 0.5, v + 0.5, 1) -> ego of the sample: the GT voxel there
  // (or one of its 26 neighbours: a surface point lies on a voxel's boundary as often as not) has the pixel's class;
  // the same pixels at 1.3 z mostly do not
  const std::string& root = test::small_synth_dataset();
  const Config cfg = pretrain_config(root);
  const auto tables = load_tables(cfg.data);
  const int32_t sample = tables->scenes[0].samples[3];
  const NuSampleData& lidar = tables->key_frame(sample, "LIDAR_TOP");
  const Occ3DLabels gt = read_occ3d_labels(
      occ_path(root + "/gts", tables->scenes[0].name, tables->samples[size_t(sample)].token), false);
  const Eigen::Matrix4d global2ego = tables->pose_of(lidar).ego2global.matrix().inverse();
  auto class_near = [&](const Eigen::Vector4d& ego, int cls) {
    const int i = int(std::floor((ego.x() + 40) / 0.4)), j = int(std::floor((ego.y() + 40) / 0.4)),
              k = int(std::floor((ego.z() + 1) / 0.4));
    for (int di = -1; di <= 1; ++di)
      for (int dj = -1; dj <= 1; ++dj)
        for (int dk = -1; dk <= 1; ++dk) {
          const int a = i + di, b = j + dj, c = k + dk;
          if (a < 0 || b < 0 || c < 0 || a >= 200 || b >= 200 || c >= 16) continue;
          if (gt.semantics[(size_t(a) * 200 + b) * 16 + c] == cls) return true;
        }
    return false;
  };
  int tested = 0, sky = 0, sky_zero = 0, matched = 0, matched_far = 0;
  for (const char* ch : {"CAM_FRONT", "CAM_BACK_LEFT"}) {
    const NuSampleData& sd = tables->key_frame(sample, ch);
    const SemanticMap map = read_semantic_map(semantic_map_path(root, sd.filename));
    ASSERT_EQ(map.depth_dm.size(), map.labels.size());
    const NuCalibratedSensor& cs = tables->calib_of(sd);
    const Eigen::Matrix4d cam2ego_sample =
        global2ego * tables->pose_of(sd).ego2global.matrix() * cs.sensor2ego.matrix();
    const Eigen::Matrix3d Kinv = cs.intrinsic.inverse();
    for (int y = 0; y < map.height; y += 2)
      for (int x = 0; x < map.width; x += 2) {
        const size_t px = size_t(y) * map.width + x;
        const int cls = map.labels[px];
        if (cls == 17) {
          ++sky;
          sky_zero += map.depth_dm[px] == 0;
          continue;
        }
        const double z = 0.1 * map.depth_dm[px];
        const Eigen::Vector3d ray = Kinv * Eigen::Vector3d(x + 0.5, y + 0.5, 1.0);
        auto ego_at = [&](double depth) {
          const Eigen::Vector3d c = depth * ray;
          return Eigen::Vector4d(cam2ego_sample * Eigen::Vector4d(c.x(), c.y(), c.z(), 1.0));
        };
        const Eigen::Vector4d p = ego_at(z);
        if (std::abs(p.x()) > 39 || std::abs(p.y()) > 39 || p.z() < -0.6 || p.z() > 5.0) continue;  // inside the grid
        ++tested;
        matched += class_near(p, cls);
        matched_far += class_near(ego_at(1.3 * z), cls);
      }
  }
  ASSERT_GT(tested, 1000);
  EXPECT_GT(sky, 100);
  EXPECT_EQ(sky_zero, sky);  // sky has no depth
  EXPECT_GT(double(matched) / tested, 0.9) << matched << " / " << tested;
  EXPECT_LT(double(matched_far) / tested, double(matched) / tested - 0.25) << matched_far << " / " << tested;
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
  // a depth member of another shape or dtype
  const std::vector<uint8_t> labels = {0, 1, 2, 3};
  const std::vector<uint16_t> depth3 = {1, 2, 3};
  write_file_bytes((d / "dshape.npz"),
                   synth::npz_bytes({{"semantics", {2, 2}, &labels}, {"depth", {3}, nullptr, &depth3}}));
  const std::string ed = test::error_of<DataError>([&] { read_semantic_map((d / "dshape.npz")); });
  EXPECT_NE(ed.find("dshape.npz"), std::string::npos) << ed;
  EXPECT_NE(ed.find("'depth'"), std::string::npos) << ed;
  EXPECT_NE(ed.find("(3,)"), std::string::npos) << ed;
  write_file_bytes((d / "dtype.npz"), synth::npz_bytes({{"semantics", {2, 2}, &labels}, {"depth", {2, 2}, &labels}}));
  const std::string et = test::error_of<DataError>([&] { read_semantic_map((d / "dtype.npz")); });
  EXPECT_NE(et.find("|u1"), std::string::npos) << et;
  // a good one reads back little-endian
  const std::vector<uint16_t> depth = {0, 1, 300, 65535};
  write_file_bytes((d / "good.npz"),
                   synth::npz_bytes({{"semantics", {2, 2}, &labels}, {"depth", {2, 2}, nullptr, &depth}}));
  EXPECT_EQ(read_semantic_map((d / "good.npz")).depth_dm, depth);
  write_file_bytes((d / "nodepth.npz"), synth::npz_bytes({{"semantics", {2, 2}, &labels}}));
  EXPECT_TRUE(read_semantic_map((d / "nodepth.npz")).depth_dm.empty());
}

TEST(BackbonePretrain, LearnsThePixelClassesAndWritesWeightsThatTrainingLoads) {
  const std::string& root = test::small_synth_dataset();
  test::TempDir d;
  Config cfg = pretrain_config(root);
  const BackbonePretrainOptions o = short_run(d / "backbone.pt", 0);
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

TEST(BackbonePretrain, LearnsDepthWithTheDepthHead) {
  const std::string& root = test::small_synth_dataset();
  test::TempDir d;
  Config cfg = pretrain_config(root);
  BackbonePretrainOptions o = short_run(d / "backbone.pt", 1.0);
  const BackbonePretrainReport r = pretrain_backbone(cfg, o);
  EXPECT_LT(r.last_depth_loss, 0.75 * r.first_depth_loss) << r.json();
  EXPECT_LT(r.first_depth_loss, std::log(double(kPretrainDepthBins)) + 1.0) << r.json();
  // held-out, after 40 steps: five times a guess among 48 bins (the demo's 400 steps reach 0.55 and a mean
  // relative error of 0.18, docs/training.md; here the error is still that of a constant, about 1)
  EXPECT_GT(r.val_depth_bin_accuracy, 0.1) << r.json();
  EXPECT_TRUE(std::isfinite(r.val_depth_abs_rel)) << r.json();
  EXPECT_NE(r.json().find("\"val_depth_abs_rel\""), std::string::npos);
  // without the head the report has no depth figures
  o.depth_weight = 0;
  o.steps = 1;
  o.eval_images = 0;
  const BackbonePretrainReport plain = pretrain_backbone(cfg, o);
  EXPECT_TRUE(std::isnan(plain.last_depth_loss));
  EXPECT_EQ(plain.json().find("depth"), std::string::npos) << plain.json();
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

TEST(BackbonePretrain, DepthWeightOnMapsWithoutDepthIsAnErrorNamingTheMap) {
  test::TempDir d;
  const Config cfg = two_frame_world(d / "world", true);
  // every map rewritten as a world of before the depth maps: the class member only
  int rewritten = 0;
  for (const auto& e : fs::recursive_directory_iterator(fs::path(d / "world") / "semantic")) {
    if (e.path().extension() != ".npz") continue;
    const SemanticMap m = read_semantic_map(e.path().string());
    write_file_bytes(e.path().string(), synth::npz_bytes({{"semantics", {m.height, m.width}, &m.labels}}));
    ++rewritten;
  }
  ASSERT_EQ(rewritten, 2 * 6);
  BackbonePretrainOptions o;
  o.out = (d / "b.pt");
  o.steps = 1;
  o.batch = 2;
  o.eval_images = 0;
  o.depth_weight = 1.0;
  const std::string e = test::error_of<DataError>([&] { pretrain_backbone(cfg, o); });
  EXPECT_NE(e.find("semantic/samples/CAM_"), std::string::npos) << e;
  EXPECT_NE(e.find("no 'depth' member"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(o.out));
  o.depth_weight = 0;  // without the depth head the same maps train
  EXPECT_EQ(pretrain_backbone(cfg, o).steps, 1);
}

TEST(BackbonePretrain, ADatasetWithoutSemanticMapsIsAnErrorThatSaysWhatToDo) {
  test::TempDir d;
  const Config cfg = two_frame_world(d / "nomaps", false);
  EXPECT_FALSE(fs::exists(fs::path(d / "nomaps") / "semantic"));
  BackbonePretrainOptions o;
  o.out = (d / "b.pt");
  const std::string e = test::error_of<DataError>([&] { pretrain_backbone(cfg, o); });
  EXPECT_NE(e.find("no semantic map"), std::string::npos) << e;
  EXPECT_NE(e.find("model.backbone.pretrained"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(o.out));
}

}  // namespace
}  // namespace sw
