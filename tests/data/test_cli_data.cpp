// `sparseworld data check|inspect|index` on the real scene-0916 tables and on the hand-made tables with GT; which
// table folder and GT the commands read when not told.
#include <filesystem>

#include "core/error.h"
#include "data/dataset.h"
#include "io/json.h"
#include "io/npz.h"
#include "data/nuscenes_tables.h"
#include "data/table_version.h"
#include "data_fixtures.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

namespace {

bool have_cli() { return std::filesystem::exists(sw::test::sw_bin()); }

/// The JSON object printed by the command (stdout + log lines: take from the first '{' line).
json::Document parse_output(const std::string& out) {
  size_t b = out.find("{\n");
  EXPECT_NE(b, std::string::npos) << out;
  size_t e = out.rfind('}');
  return json::Document::from_string(out.substr(b, e - b + 1), "cli output");
}

Eigen::Matrix4d mat4(const json::Value& v) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v.items.at(r).items.at(c).number;
  return m;
}

Eigen::Vector3d project(const Eigen::Matrix4d& m, const Eigen::Vector3d& p) {
  Eigen::Vector4d q = m * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
  return Eigen::Vector3d(q.x() / q.z(), q.y() / q.z(), q.z());
}

}  // namespace

TEST(CliData, InspectRealScene0916) {
  SW_REQUIRE_REALDATA(shared);
  if (!have_cli()) GTEST_SKIP() << "sparseworld binary not built";
  const std::string root = shared + "/realdata/nuScenes-Minimal-Visualization/data";
  // frame 0 of scene-0916: history is clipped (repeat current), images exist
  auto r = sw::test::run(sw::test::sw_bin() + " data inspect --dataroot " + root +
                         " --version v1.0-mini-extract --token b5989651183643369174912bc5641d3b");
  ASSERT_EQ(r.code, 0) << r.output;
  auto d = parse_output(r.output);
  const json::Value& o = d.root();
  EXPECT_EQ(o.find("scene")->str, "scene-0916");
  EXPECT_EQ(o.find("frame_idx")->number, 0);
  EXPECT_FALSE(o.find("in_index")->boolean);
  ASSERT_EQ(o.find("history_tokens")->items.size(), 5u);
  for (const auto& h : o.find("history_tokens")->items) EXPECT_EQ(h.str, "b5989651183643369174912bc5641d3b");
  const auto& cams = o.find("cameras")->items;
  ASSERT_EQ(cams.size(), 30u);
  const char* order[6] = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT",
                          "CAM_BACK_RIGHT"};
  for (int i = 0; i < 30; ++i) EXPECT_EQ(cams[i].find("channel")->str, order[i % 6]);
  EXPECT_TRUE(cams[0].find("image_exists")->boolean);
  // 10 m ahead lands inside CAM_FRONT, 10 m behind inside CAM_BACK
  Eigen::Vector3d f = project(mat4(*cams[0].find("ego2img")), {10, 0, 1});
  EXPECT_TRUE(f.z() > 0 && f.x() > 0 && f.x() < 1600 && f.y() > 0 && f.y() < 900) << f.transpose();
  Eigen::Vector3d b = project(mat4(*cams[3].find("ego2img")), {-10, 0, 1});
  EXPECT_TRUE(b.z() > 0 && b.x() > 0 && b.x() < 1600 && b.y() > 0 && b.y() < 900) << b.transpose();
  // ego2img of the current frame ~ K · inv(sensor2ego) (camera and LiDAR ego poses are ms apart)
  for (int v = 0; v < 6; ++v) {
    Eigen::Matrix4d k4 = Eigen::Matrix4d::Identity();
    for (int r2 = 0; r2 < 3; ++r2)
      for (int c = 0; c < 3; ++c) k4(r2, c) = cams[v].find("intrinsic")->items[r2].items[c].number;
    Eigen::Matrix4d s2e = mat4(*cams[v].find("sensor2ego"));
    Eigen::Vector3d p = s2e.topLeftCorner<3, 3>() * Eigen::Vector3d(0, 0, 20) + s2e.topRightCorner<3, 1>();
    Eigen::Vector3d u1 = project(mat4(*cams[v].find("ego2img")), p), u2 = project(k4 * s2e.inverse(), p);
    EXPECT_NEAR(u1.x(), u2.x(), 40) << order[v];
    EXPECT_NEAR(u1.y(), u2.y(), 10) << order[v];
  }
  EXPECT_EQ(o.find("ego_fut_traj")->items.size(), 6u);
  EXPECT_EQ(o.find("ego_fut_waypoints")->items.size(), 6u);
  EXPECT_EQ(o.find("ego_state")->items.size(), 21u);
  EXPECT_EQ(o.find("occ_gt"), nullptr);

  // a token beyond the images (frame 30): metadata still printed, images flagged absent
  auto t = NuScenesTables::load(root, "v1.0-mini-extract");
  const std::string tok30 = t.samples[t.scenes[t.find_scene_by_name("scene-0916")].samples[30]].token;
  auto late = sw::test::run(sw::test::sw_bin() + " data inspect --dataroot " + root +
                            " --version v1.0-mini-extract --token " + tok30);
  ASSERT_EQ(late.code, 0) << late.output;
  auto ld = parse_output(late.output);
  EXPECT_TRUE(ld.root().find("in_index")->boolean);
  EXPECT_FALSE(ld.root().find("cameras")->items[0].find("image_exists")->boolean);
  EXPECT_EQ(ld.root().find("ego_fut_traj")->items.size(), 6u);
  auto bad = sw::test::run(sw::test::sw_bin() + " data inspect --dataroot " + root +
                           " --version v1.0-mini-extract --token nope");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.output.find("no sample with token 'nope'"), std::string::npos) << bad.output;
}

TEST(CliData, CheckRealScene0916) {
  SW_REQUIRE_REALDATA(shared);
  if (!have_cli()) GTEST_SKIP() << "sparseworld binary not built";
  const std::string root = shared + "/realdata/nuScenes-Minimal-Visualization/data";
  auto r = sw::test::run(sw::test::sw_bin() + " data check --dataroot " + root + " --version v1.0-mini-extract");
  EXPECT_EQ(r.code, 1) << r.output;  // only 16 of 81 key frames have images
  auto d = parse_output(r.output);
  const json::Value& o = d.root();
  EXPECT_EQ(o.find("scenes")->number, 2);
  EXPECT_EQ(o.find("samples")->number, 81);
  EXPECT_EQ(o.find("temporal_samples")->number, (40 - 12) + (41 - 12));
  EXPECT_EQ(o.find("camera_images")->number, 81 * 6);
  EXPECT_EQ(o.find("camera_images_missing")->number, (81 - 16) * 6);
  EXPECT_FALSE(o.find("ok")->boolean);
  auto m = sw::test::run(sw::test::sw_bin() + " data check --metadata-only --dataroot " + root +
                         " --version v1.0-mini-extract");
  EXPECT_EQ(m.code, 0) << m.output;
}

TEST(CliData, InspectWithGt) {
  if (!have_cli()) GTEST_SKIP() << "sparseworld binary not built";
  TempDir d;
  sw::test::write_tiny_tables(d / "v1.0-synth", 20);
  for (int f = 0; f < 20; ++f) {
    std::vector<uint8_t> sem(occ::kGridVoxels, occ::kFree);
    for (int i = 0; i <= f; ++i) sem[(static_cast<size_t>(i) * 200 + 100) * 16 + 4] = 4;  // f+1 voxels
    write_occ3d_labels(d / ("gts/scene-0001/s" + std::to_string(f) + "/labels.npz"), sem);
  }
  auto r = sw::test::run(sw::test::sw_bin() + " data inspect --dataroot " + d.path.string() +
                         " --version v1.0-synth --token s6 --occ-root " + (d / "gts"));
  ASSERT_EQ(r.code, 0) << r.output;
  auto doc = parse_output(r.output);
  const json::Value* g = doc.root().find("occ_gt");
  ASSERT_NE(g, nullptr);
  const auto& counts = g->find("points_per_frame")->items;
  ASSERT_EQ(counts.size(), 7u);
  for (int k = 0; k <= 6; ++k) EXPECT_EQ(counts[k].number, 6 + k + 1);
  EXPECT_GT(g->find("stacked_points")->number, 7);
  EXPECT_EQ(doc.root().find("planning_boxes_per_future_frame")->items[0].number, 2);
  auto c = sw::test::run(sw::test::sw_bin() + " data check --dataroot " + d.path.string() +
                         " --version v1.0-synth --occ-root " + (d / "gts"));
  auto cd = parse_output(c.output);
  EXPECT_EQ(cd.root().find("occ_gt_present")->number, 20);
  EXPECT_EQ(cd.root().find("occ_gt_missing")->number, 0);
  EXPECT_EQ(cd.root().find("occ_gt_validated")->number, 3);
  EXPECT_EQ(cd.root().find("camera_images_missing")->number, 120);  // the fixture writes no JPEGs
}

TEST(CliData, TableFolderIsTheOnlyOneOrTheNamedOne) {
  TempDir d;
  EXPECT_NE(test::error_of<DataError>([&] { resolve_table_version(d / "absent", ""); }).find("is not a folder"),
            std::string::npos);
  const std::string none = test::error_of<DataError>([&] { resolve_table_version(d.path.string(), ""); });
  EXPECT_NE(none.find("has no nuScenes table folder"), std::string::npos) << none;
  std::filesystem::create_directories(d / "v1.0-mini");
  std::filesystem::create_directories(d / "samples");
  EXPECT_EQ(resolve_table_version(d.path.string(), ""), "v1.0-mini");
  EXPECT_EQ(resolve_table_version(d.path.string(), "v1.0-mini"), "v1.0-mini");
  const std::string named = test::error_of<DataError>([&] { resolve_table_version(d.path.string(), "v1.0-trainval"); });
  EXPECT_NE(named.find("nuScenes table folder not found"), std::string::npos) << named;
  EXPECT_NE(named.find("has v1.0-mini"), std::string::npos) << named;
  std::filesystem::create_directories(d / "v1.0-test");
  EXPECT_EQ(table_versions(d.path.string()), (std::vector<std::string>{"v1.0-mini", "v1.0-test"}));
  const std::string several = test::error_of<ConfigError>([&] { resolve_table_version(d.path.string(), ""); });
  EXPECT_NE(several.find("v1.0-mini, v1.0-test): pass --version"), std::string::npos) << several;
  EXPECT_EQ(resolve_table_version(d.path.string(), "v1.0-test"), "v1.0-test");
}

TEST(CliData, CommandsFindTheTableFolderAndTheGtOfTheLayout) {
  if (!have_cli()) GTEST_SKIP() << "sparseworld binary not built";
  TempDir d;
  sw::test::write_tiny_tables(d / "v1.0-synth", 20);
  const std::string root = d.path.string();
  // no gts/ folder: the GT is not checked (and not required)
  auto plain = sw::test::run(sw::test::sw_bin() + " data check --dataroot " + root);
  auto pd = parse_output(plain.output);
  EXPECT_EQ(pd.root().find("version")->str, "v1.0-synth");  // detected, not v1.0-trainval
  EXPECT_EQ(pd.root().find("occ_gt_present"), nullptr) << plain.output;
  // <dataroot>/gts is checked by default, one frame missing
  for (int f = 0; f < 19; ++f) {
    std::vector<uint8_t> sem(occ::kGridVoxels, occ::kFree);
    write_occ3d_labels(d / ("gts/scene-0001/s" + std::to_string(f) + "/labels.npz"), sem);
  }
  auto c = sw::test::run(sw::test::sw_bin() + " data check --dataroot " + root);
  EXPECT_EQ(c.code, 1) << c.output;
  auto cd = parse_output(c.output);
  EXPECT_EQ(cd.root().find("occ_root")->str, d / "gts");
  EXPECT_EQ(cd.root().find("occ_gt_present")->number, 19);
  EXPECT_EQ(cd.root().find("occ_gt_missing")->number, 1);
  EXPECT_EQ(cd.root().find("occ_gt_validated")->number, 3);
  EXPECT_NE(cd.root().find("first_missing_occ_gt")->str.find("s19"), std::string::npos);
  auto idx = sw::test::run(sw::test::sw_bin() + " data index --dataroot " + root);
  EXPECT_EQ(idx.code, 0) << idx.output;
  auto ins = sw::test::run(sw::test::sw_bin() + " data inspect --dataroot " + root + " --token s3");
  EXPECT_EQ(ins.code, 0) << ins.output;
  EXPECT_NE(parse_output(ins.output).root().find("occ_gt"), nullptr) << ins.output;  // GT of the layout read
  // a named folder that does not exist, or two folders and none named: errors listing what is there
  auto wrong = sw::test::run(sw::test::sw_bin() + " data check --dataroot " + root + " --version v1.0-trainval");
  EXPECT_EQ(wrong.code, 1) << wrong.output;
  EXPECT_NE(wrong.output.find("has v1.0-synth"), std::string::npos) << wrong.output;
  std::filesystem::create_directories(d / "v1.0-mini");
  auto two = sw::test::run(sw::test::sw_bin() + " data check --dataroot " + root);
  EXPECT_EQ(two.code, 2) << two.output;
  EXPECT_NE(two.output.find("v1.0-mini, v1.0-synth): pass --version"), std::string::npos) << two.output;
}

TEST(CliData, UnknownSceneListsTheScenesThereAre) {
  TempDir d;
  sw::test::write_tiny_tables(d / "v1.0-synth", 3);
  const NuScenesTables t = NuScenesTables::load(d.path.string(), "v1.0-synth");
  EXPECT_EQ(require_scene(t, "scene-0001"), 0);
  const std::string msg = test::error_of<DataError>([&] { require_scene(t, "scene-0002"); });
  EXPECT_NE(msg.find("scene 'scene-0002' is not in"), std::string::npos) << msg;
  EXPECT_NE(msg.find("did you mean 'scene-0001'?"), std::string::npos) << msg;
  EXPECT_NE(msg.find("(1 scene: scene-0001)"), std::string::npos) << msg;
  if (!have_cli()) GTEST_SKIP() << "sparseworld binary not built";
  // `infer` checks the scene before it loads the checkpoint
  auto r = sw::test::run(sw::test::sw_bin() + " infer --config " + std::string(SW_SOURCE_DIR) +
                         "/configs/tiny.yaml --dataroot " + d.path.string() + " --checkpoint " + (d / "absent.pt") +
                         " --scene scene-9999 --out " + (d / "out"));
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("scene 'scene-9999' is not in"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("scene-0001"), std::string::npos) << r.output;
}
