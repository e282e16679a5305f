// Whole-sample loading and collation: GT on the hand-made tables, images on the real scene-0916 frames.
#include <chrono>
#include <fstream>
#include <sstream>
#include <set>

#include "core/error.h"
#include "data/dataset.h"
#include "data/official_splits.h"
#include "io/npz.h"
#include "data_fixtures.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

TEST(Dataset, SplitsAndGtLoading) {
  TempDir d;
  sw::test::write_tiny_tables(d / "v1.0-synth", 20);
  DataConfig tcfg;
  tcfg.dataroot = d.path.string();
  tcfg.version = "v1.0-synth";
  auto t = load_tables(tcfg);  // cache_index defaults to on: writes sw_index.bin
  EXPECT_TRUE(std::filesystem::exists(d / "v1.0-synth/sw_index.bin"));
  EXPECT_EQ(load_tables(tcfg)->samples.size(), 20u);  // from the cache
  // one GT file per key frame; voxel (0,0,0) holds the frame number so the order can be checked
  for (int f = 0; f < 20; ++f) {
    std::vector<uint8_t> sem(occ::kGridVoxels, occ::kFree);
    sem[0] = static_cast<uint8_t>(f % 17);
    write_occ3d_labels(occ_path(d / "gts", "scene-0001", "s" + std::to_string(f)), sem, f % 2 == 0);
  }
  sw::test::write_file(d / "list.txt", "# my split\nscene-0001\n");
  EXPECT_EQ(resolve_split(*t, d / "list.txt"), std::vector<int32_t>{0});
  EXPECT_EQ(resolve_split(*t, "all"), std::vector<int32_t>{0});
  sw::test::write_file(d / "bad.txt", "scene-9999\n");
  EXPECT_THROW(resolve_split(*t, d / "bad.txt"), DataError);
  // no <dataroot>/splits/train.txt: the shipped official list is used; of its 700 scenes only scene-0001 is here
  EXPECT_EQ(resolve_split(*t, "train"), std::vector<int32_t>{0});
  EXPECT_THROW(resolve_split(*t, "val"), DataError);  // none of the 150 official val scenes is here
  sw::test::write_file(d / "splits/train.txt", "scene-0001\n");
  EXPECT_EQ(resolve_split(*t, "train").size(), 1u);

  DataConfig cfg;
  cfg.dataroot = d.path.string();
  cfg.occ_root = d / "gts";
  OccDataset ds(t, cfg, {5, 6}, "all", /*train=*/false);
  ds.options().load_images = false;
  ASSERT_EQ(ds.size(), 8u);
  LoadedSample s = ds.get(2);  // current frame 7
  EXPECT_EQ(s.token, "s7");
  EXPECT_FALSE(s.images.defined());
  EXPECT_EQ(s.ego2img.sizes(), (std::vector<int64_t>{30, 4, 4}));
  EXPECT_EQ(s.occ.sizes(), (std::vector<int64_t>{7, 200, 200, 16}));
  for (int k = 0; k <= 6; ++k) EXPECT_EQ(s.occ[k][0][0][0].item<int>(), 7 + k);
  EXPECT_EQ(s.traj.sizes(), (std::vector<int64_t>{6, 2}));
  EXPECT_EQ(s.fut2cur.sizes(), (std::vector<int64_t>{6, 4, 4}));
  EXPECT_EQ(s.ego_state.sizes(), (std::vector<int64_t>{21}));
  EXPECT_EQ(s.image_paths.size(), 30u);
  // test transform: IDA · ego2img; the float32 matrix equals the double product cast last
  TemporalSample ts = build_temporal_sample(*t, t->find_sample("s7"), {});
  Eigen::Matrix4d e = test_augmentation(900, 1600, 256, 704).ida() * ts.cameras[13].ego2img;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) EXPECT_EQ(s.ego2img[13][r][c].item<float>(), static_cast<float>(e(r, c)));

  SampleBatch b = collate({ds.get(0), ds.get(1)});
  EXPECT_EQ(b.size(), 2);
  EXPECT_EQ(b.occ.sizes(), (std::vector<int64_t>{2, 7, 200, 200, 16}));
  EXPECT_EQ(b.traj.sizes(), (std::vector<int64_t>{2, 6, 2}));
  EXPECT_FALSE(b.images.defined());
  EXPECT_EQ(b.tokens, (std::vector<std::string>{"s5", "s6"}));

  // tiny config: 3 frames -> 18 images; ego-state table mode
  std::string row = "s5";
  for (int i = 0; i < 21; ++i) row += " " + std::to_string(i);
  sw::test::write_file(d / "es.txt", row + "\n");
  cfg.ego_state = EgoStateSource::kTable;
  cfg.ego_state_table = d / "es.txt";
  OccDataset tiny(t, cfg, {3, 6}, "all", false);
  tiny.options().load_images = false;
  tiny.options().load_occ = false;
  LoadedSample x = tiny.get(0);
  EXPECT_EQ(x.ego2img.size(0), 18);
  EXPECT_FALSE(x.occ.defined());
  EXPECT_EQ(x.ego_state[20].item<float>(), 20.f);
  EXPECT_THROW(tiny.get(1), DataError);  // s6 not in the table
  // a missing GT file names the path
  std::filesystem::remove(occ_path(d / "gts", "scene-0001", "s9"));
  try {
    ds.get(0);
    FAIL();
  } catch (const DataError& err) {
    EXPECT_NE(std::string(err.what()).find("scene-0001/s9/labels.npz: cannot open file"), std::string::npos)
        << err.what();
  }
}

TEST(Dataset, RealImagesScene0916) {
  SW_REQUIRE_REALDATA(shared);
  const std::string root = shared + "/realdata/nuScenes-Minimal-Visualization/data";
  auto t = std::make_shared<NuScenesTables>(NuScenesTables::load(root, "v1.0-mini-extract"));
  TempDir d;
  sw::test::write_file(d / "split.txt", "scene-0916\n");
  DataConfig cfg;
  cfg.dataroot = root;
  OccDataset test_ds(t, cfg, {5, 6}, d / "split.txt", /*train=*/false);
  test_ds.options().load_occ = false;
  ASSERT_EQ(test_ds.size(), 29u);
  auto t0 = std::chrono::steady_clock::now();
  LoadedSample s = test_ds.get(0);
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ perf ] one sample (30 JPEG decodes + Pillow resizes + matrices): %.3f s\n", secs);
  EXPECT_EQ(s.scene, "scene-0916");
  ASSERT_EQ(s.images.sizes(), (std::vector<int64_t>{30, 3, 256, 704}));
  // image 0 = CAM_FRONT of the current frame through the test transform
  ImageU8 ref = apply_augmentation(read_jpeg(s.image_paths[0]), test_augmentation(900, 1600, 256, 704));
  EXPECT_TRUE(torch::equal(s.images[0], normalize_image(ref)));
  EXPECT_NE(s.image_paths[0].find("CAM_FRONT"), std::string::npos);
  EXPECT_NE(s.image_paths[29].find("CAM_BACK_RIGHT"), std::string::npos);
  EXPECT_LT(s.images.abs().max().item<float>(), 3.0f);

  // training draws: reproducible per (seed, index), and the IDA is consistent with the draw
  OccDataset train_ds(t, cfg, {5, 6}, d / "split.txt", /*train=*/true);
  train_ds.options().load_occ = false;
  train_ds.options().load_images = false;
  LoadedSample a = train_ds.get(3, 11), b = train_ds.get(3, 11), c = train_ds.get(3, 12);
  EXPECT_TRUE(torch::equal(a.ego2img, b.ego2img));
  EXPECT_EQ(a.aug.resize, b.aug.resize);
  EXPECT_NE(a.aug.resize, c.aug.resize);
  EXPECT_GE(a.aug.resize, 0.38);
  EXPECT_LT(a.aug.resize, 0.55);
}

namespace sw {
namespace {

TEST(Dataset, OfficialSplitsShipWithTheProject) {
  SW_REQUIRE_REALDATA(shared);
  const std::string root = shared + "/realdata/nuScenes-Minimal-Visualization/data";
  auto t = NuScenesTables::load(root, "v1.0-mini-extract");
  // the extract holds scene-0916 (official val) and scene-0523 (official val too); train has neither
  auto val = resolve_split(t, "val");
  ASSERT_EQ(val.size(), 2u);
  std::set<std::string> names;
  for (auto s : val) names.insert(t.scenes[s].name);
  EXPECT_TRUE(names.count("scene-0916"));
  EXPECT_TRUE(names.count("scene-0523"));
  auto mini_val = resolve_split(t, "mini_val");  // scene-0103 absent, scene-0916 present
  ASSERT_EQ(mini_val.size(), 1u);
  EXPECT_EQ(t.scenes[mini_val[0]].name, "scene-0916");
  EXPECT_THROW(resolve_split(t, "train"), DataError);  // none of the 700 train scenes is in the extract
}

TEST(Dataset, ShippedSplitListsHaveTheOfficialSizes) {
  // the lists compiled into the program are configs/splits/*.txt byte for byte, with the official scene counts
  auto count = [](const std::string& name) {
    std::ifstream f(std::string(SW_SOURCE_DIR) + "/configs/splits/" + name + ".txt");
    const std::string file((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const char* built_in = official_split_list(name);
    EXPECT_NE(built_in, nullptr) << name;
    EXPECT_EQ(built_in ? std::string(built_in) : std::string(), file) << name;
    std::istringstream in(file);
    std::string line;
    size_t n = 0;
    while (std::getline(in, line)) n += !line.empty() && line[0] != '#';
    return n;
  };
  EXPECT_EQ(count("train"), 700u);
  EXPECT_EQ(count("val"), 150u);
  EXPECT_EQ(count("test"), 150u);
  EXPECT_EQ(count("mini_train"), 8u);
  EXPECT_EQ(count("mini_val"), 2u);
  EXPECT_EQ(official_split_list("trainval"), nullptr);
  EXPECT_EQ(official_split_list("../train"), nullptr);
}

}  // namespace
}  // namespace sw
