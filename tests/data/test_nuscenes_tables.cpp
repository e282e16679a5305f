// nuScenes table index: real scene-0916/scene-0523 tables and hand-made broken tables.
#include <cmath>

#include "core/error.h"
#include "data/nuscenes_tables.h"
#include "data_fixtures.h"
#include "test_util.h"

using namespace sw;
using sw::test::tables_load_error;
using sw::test::TempDir;
using sw::test::write_file;

TEST(NuScenesTables, RealMiniExtract) {
  SW_REQUIRE_REALDATA(shared);
  auto t = NuScenesTables::load(shared + "/realdata/nuScenes-Minimal-Visualization/data", "v1.0-mini-extract");
  ASSERT_EQ(t.scenes.size(), 2u);
  EXPECT_EQ(t.samples.size(), 81u);
  int32_t s916 = t.find_scene_by_name("scene-0916");
  ASSERT_GE(s916, 0);
  const NuScene& sc = t.scenes[s916];
  ASSERT_EQ(sc.samples.size(), 41u);
  EXPECT_EQ(t.samples[sc.samples.front()].token, "b5989651183643369174912bc5641d3b");
  for (size_t f = 0; f < sc.samples.size(); ++f) {
    const NuSample& s = t.samples[sc.samples[f]];
    EXPECT_EQ(s.frame_idx, static_cast<int32_t>(f));
    if (f > 0) EXPECT_GT(s.timestamp, t.samples[sc.samples[f - 1]].timestamp);
    // every key frame has the 6 cameras + LIDAR_TOP
    for (const char* ch : {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT",
                           "CAM_BACK_RIGHT", "LIDAR_TOP"}) {
      const NuSampleData& sd = t.key_frame(sc.samples[f], ch);
      EXPECT_EQ(t.channel_of(sd), ch);
      EXPECT_NE(sd.filename.find(ch), std::string::npos);
      EXPECT_NEAR(t.pose_of(sd).ego2global.rotation.norm(), 1.0, 1e-12);
    }
  }
  const NuSampleData& cam = t.key_frame(sc.samples[0], "CAM_FRONT");
  EXPECT_TRUE(t.calib_of(cam).has_intrinsic);
  EXPECT_EQ(cam.width, 1600);
  EXPECT_EQ(cam.height, 900);
  EXPECT_GT(t.calib_of(cam).intrinsic(0, 0), 1000.0);  // focal length ~1266 px
  EXPECT_FALSE(t.calib_of(t.key_frame(sc.samples[0], "LIDAR_TOP")).has_intrinsic);
  EXPECT_GT(t.sample_data_records_total, t.sample_data.size());  // sweeps were skipped
  EXPECT_GT(t.annotations.size(), 1000u);
  size_t ann_total = 0;
  for (const auto& s : t.samples) ann_total += s.anns.size();
  EXPECT_EQ(ann_total, t.annotations.size());
  EXPECT_FALSE(t.category_of(t.annotations[0]).empty());
  EXPECT_THROW(t.sample_index("no-such-token"), DataError);
}

TEST(NuScenesTables, TinyHandMadeTables) {
  TempDir d;
  sw::test::write_tiny_tables(d / "v1.0-synth", 3);
  auto t = NuScenesTables::load(d.path.string(), "v1.0-synth");
  ASSERT_EQ(t.samples.size(), 3u);
  EXPECT_EQ(t.samples[t.scenes[0].samples[2]].frame_idx, 2);
  // quaternion stored as (w,x,y,z) and normalised: [2,0,0,0] -> identity
  const NuSampleData& l = t.key_frame(0, "LIDAR_TOP");
  EXPECT_NEAR(t.pose_of(l).ego2global.rotation.w(), 1.0, 1e-15);
}

TEST(NuScenesTables, ErrorsNameFileAndToken) {
  {
    TempDir d;
    sw::test::write_tiny_tables(d / "v1.0-synth", 3);
    std::filesystem::remove(d / "v1.0-synth/ego_pose.json");
    std::string e = tables_load_error(d.path.string());
    EXPECT_NE(e.find("ego_pose.json: required nuScenes table is missing"), std::string::npos) << e;
  }
  {
    TempDir d;
    sw::test::write_tiny_tables(d / "v1.0-synth", 3, "dangling_scene");
    std::string e = tables_load_error(d.path.string());
    EXPECT_NE(e.find("sample.json: record 1 (token s1): field 'scene_token' = 'nope'"), std::string::npos) << e;
  }
  {
    TempDir d;
    sw::test::write_tiny_tables(d / "v1.0-synth", 3, "duplicate_sample");
    std::string e = tables_load_error(d.path.string());
    EXPECT_NE(e.find("sample.json: record 2 (token s1): duplicate token"), std::string::npos) << e;
  }
  {
    TempDir d;
    sw::test::write_tiny_tables(d / "v1.0-synth", 3, "nan_pose");
    std::string e = tables_load_error(d.path.string());
    EXPECT_NE(e.find("ego_pose.json: record 0 (token ep0_LIDAR_TOP): field 'translation' is not finite"),
              std::string::npos)
        << e;
  }
  {
    TempDir d;
    sw::test::write_tiny_tables(d / "v1.0-synth", 3, "dangling_pose");
    std::string e = tables_load_error(d.path.string());
    EXPECT_NE(e.find("sample_data sd0_LIDAR_TOP: ego_pose_token 'missing' is not a token of ego_pose.json"),
              std::string::npos)
        << e;
  }
  {
    TempDir d;
    sw::test::write_tiny_tables(d / "v1.0-synth", 3, "bad_json");
    std::string e = tables_load_error(d.path.string());
    EXPECT_NE(e.find("sensor.json: line"), std::string::npos) << e;
  }
  {
    TempDir d;
    std::string e = tables_load_error(d.path.string());
    EXPECT_NE(e.find("nuScenes table folder not found"), std::string::npos) << e;
  }
}
