// Temporal samples: index rule, history/future clipping, projection matrices, trajectory, ego state,
// planning boxes — on the hand-made tables (closed-form geometry) and the real scene-0916 tables.
#include <cmath>

#include "core/error.h"
#include "data/temporal.h"
#include "data_fixtures.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

namespace {

struct Fixture {
  TempDir dir;
  NuScenesTables t;
  explicit Fixture(int n = 20) {
    sw::test::write_tiny_tables(dir / "v1.0-synth", n);
    t = NuScenesTables::load(dir.path.string(), "v1.0-synth");
  }
  int32_t frame(int f) const { return t.find_sample("s" + std::to_string(f)); }
};

Eigen::Vector3d project(const Eigen::Matrix4d& m, const Eigen::Vector3d& p) {
  Eigen::Vector4d q = m * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
  return Eigen::Vector3d(q.x() / q.z(), q.y() / q.z(), q.z());
}

Eigen::Vector3d lidar_origin_in(int c, int k) {  // P_k in the LiDAR frame of c, from the fixture's closed form
  Eigen::Isometry3d gc = sw::test::fixture_ego_pose(c) * sw::test::fixture_sensor2ego(6);
  Eigen::Isometry3d gk = sw::test::fixture_ego_pose(k) * sw::test::fixture_sensor2ego(6);
  return (gc.inverse() * gk).translation();
}

}  // namespace

TEST(Temporal, IndexRule) {
  Fixture fx(20);
  auto idx = scene_sample_indices(fx.t, 0, {});
  ASSERT_EQ(idx.size(), 8u);  // n - 12
  EXPECT_EQ(fx.t.samples[idx.front()].frame_idx, 5);
  EXPECT_EQ(fx.t.samples[idx.back()].frame_idx, 12);  // n - 8
  EXPECT_EQ(temporal_index(fx.t, {}, {3, 6}).size(), 8u);  // tiny config (T = 3) keeps the reference set
  EXPECT_EQ(scene_sample_indices(fx.t, 0, {8, 6}).size(), 5u);  // T = 8: c in [8, 12]
  EXPECT_EQ(scene_sample_indices(fx.t, 0, {5, 8}).size(), 6u);  // F = 8: c in [5, 10]
  Fixture small(12);
  EXPECT_TRUE(scene_sample_indices(small.t, 0, {}).empty());
}

TEST(Temporal, HistoryFutureAndClipping) {
  Fixture fx(20);
  TemporalSample s = build_temporal_sample(fx.t, fx.frame(5), {});
  EXPECT_TRUE(s.in_index);
  EXPECT_EQ(s.history_tokens, (std::vector<std::string>{"s5", "s4", "s3", "s2", "s1"}));
  EXPECT_EQ(s.future_tokens, (std::vector<std::string>{"s6", "s7", "s8", "s9", "s10", "s11"}));
  ASSERT_EQ(s.cameras.size(), 30u);
  EXPECT_EQ(s.cameras[0].channel, "CAM_FRONT");
  EXPECT_EQ(s.cameras[1].channel, "CAM_FRONT_RIGHT");
  EXPECT_EQ(s.cameras[5].channel, "CAM_BACK_RIGHT");
  EXPECT_EQ(s.cameras[6].sample_token, "s4");  // frame-major
  EXPECT_EQ(s.cameras[29].filename, "samples/CAM_BACK_RIGHT/sd1_CAM_BACK_RIGHT.jpg");

  TemporalSample a = build_temporal_sample(fx.t, fx.frame(2), {});
  EXPECT_FALSE(a.in_index);
  EXPECT_EQ(a.history_tokens, (std::vector<std::string>{"s2", "s1", "s0", "s2", "s2"}));  // repeat current
  TemporalSample b = build_temporal_sample(fx.t, fx.frame(17), {3, 6});
  EXPECT_EQ(b.history_tokens.size(), 3u);
  EXPECT_EQ(b.future_tokens, (std::vector<std::string>{"s18", "s19", "s19", "s19", "s19", "s19"}));
  EXPECT_EQ(b.traj_mask, (std::vector<float>{1, 1, 0, 0, 0, 0}));
  EXPECT_EQ(b.traj[2], Eigen::Vector2d::Zero());
  EXPECT_EQ(b.waypoints[5], b.waypoints[1]);
}

TEST(Temporal, ProjectionMatricesMatchClosedForm) {
  Fixture fx(20);
  const int c = 7;
  TemporalSample s = build_temporal_sample(fx.t, fx.frame(c), {});
  Eigen::Matrix3d K = sw::test::fixture_K();
  for (int h = 0; h < 5; ++h) {
    for (int v = 0; v < 6; ++v) {
      const CameraFrame& cf = s.cameras[h * 6 + v];
      // closed form: current ego -> global -> camera of frame c-h at its own (fractional) time
      Eigen::Isometry3d cam2global = sw::test::fixture_ego_pose(c - h + 0.02 * (v + 1)) *
                                     sw::test::fixture_sensor2ego(v);
      for (Eigen::Vector3d p : {Eigen::Vector3d(10, 1, 1), Eigen::Vector3d(-7, 3, 0.5), Eigen::Vector3d(2, -9, 2)}) {
        Eigen::Vector3d pc = cam2global.inverse() * (sw::test::fixture_ego_pose(c) * p);
        Eigen::Vector3d uvd = project(cf.ego2img, p);
        if (pc.z() <= 0.1) continue;
        Eigen::Vector3d e = K * pc;
        EXPECT_NEAR(uvd.x(), e.x() / e.z(), 1e-6);
        EXPECT_NEAR(uvd.y(), e.y() / e.z(), 1e-6);
        EXPECT_NEAR(uvd.z(), pc.z(), 1e-9);
      }
    }
  }
  // a point 10 m ahead lands in CAM_FRONT near the principal point; 10 m behind lands in CAM_BACK
  Eigen::Vector3d f = project(s.cameras[0].ego2img, {10, 0, 1.5});
  EXPECT_NEAR(f.x(), 800, 30);
  EXPECT_GT(f.z(), 0);
  Eigen::Vector3d bk = project(s.cameras[3].ego2img, {-10, 0, 1.5});
  EXPECT_NEAR(bk.x(), 800, 30);
  EXPECT_GT(bk.z(), 0);
}

TEST(Temporal, FutureTransformsTrajectoryAndEgoState) {
  Fixture fx(20);
  const int c = 6;
  TemporalSample s = build_temporal_sample(fx.t, fx.frame(c), {});
  ASSERT_EQ(s.fut2cur.size(), 6u);
  for (int k = 1; k <= 6; ++k) {
    Eigen::Matrix4d e = (sw::test::fixture_ego_pose(c).inverse() * sw::test::fixture_ego_pose(c + k)).matrix();
    EXPECT_TRUE(s.fut2cur[k - 1].isApprox(e, 1e-12)) << k;
    Eigen::Vector3d pk = lidar_origin_in(c, c + k), pk1 = lidar_origin_in(c, c + k - 1);
    EXPECT_NEAR(s.traj[k - 1].x(), pk.x() - pk1.x(), 1e-9);
    EXPECT_NEAR(s.traj[k - 1].y(), pk.y() - pk1.y(), 1e-9);
    EXPECT_NEAR(s.waypoints[k - 1].x(), pk.x(), 1e-9);
    EXPECT_NEAR(s.waypoints[k - 1].y(), pk.y(), 1e-9);
  }
  // LiDAR frame: y forward; the ego drives forward about 2 m (plus 0.1(2f+1)) per 0.5 s step
  EXPECT_GT(s.traj[0].y(), 1.9);
  EXPECT_GT(s.traj[0].y(), 1.5 * std::abs(s.traj[0].x()));
  // ego state: a, cmd, v, x_1..x_4 (temporal.h)
  const auto& e = s.ego_state;
  Eigen::Vector3d v = (lidar_origin_in(c, c) - lidar_origin_in(c, c - 1)) / 0.5;
  Eigen::Vector3d v1 = (lidar_origin_in(c, c - 1) - lidar_origin_in(c, c - 2)) / 0.5;
  Eigen::Vector3d a = (v - v1) / 0.5;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(e[i], a[i], 1e-6);
    EXPECT_NEAR(e[6 + i], v[i], 1e-6);
  }
  double x6 = lidar_origin_in(c, c + 6).x();
  int cmd = x6 >= 2 ? 0 : (x6 <= -2 ? 1 : 2);
  EXPECT_EQ(cmd, 1);  // the fixture curves to the left (ego +y, LiDAR -x)
  EXPECT_EQ(e[3], 0.0);
  EXPECT_EQ(e[4], 1.0);
  EXPECT_EQ(e[5], 0.0);
  for (int k = 1; k <= 4; ++k)
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(e[9 + 3 * (k - 1) + i], lidar_origin_in(c, c - k)[i], 1e-9);
  // at the scene start the velocity and acceleration clip to zero
  TemporalSample z = build_temporal_sample(fx.t, fx.frame(0), {});
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(z.ego_state[i], 0.0);
    EXPECT_EQ(z.ego_state[6 + i], 0.0);
  }
}

TEST(Temporal, PlanningBoxes) {
  Fixture fx(20);
  const int c = 5;
  TemporalSample s = build_temporal_sample(fx.t, fx.frame(c), {});
  ASSERT_EQ(s.boxes.size(), 6u);
  for (int k = 1; k <= 6; ++k) {
    ASSERT_EQ(s.boxes[k - 1].size(), 2u);  // car + pedestrian; the barrier is neither vehicle.* nor human.*
    const PlanningBox& car = s.boxes[k - 1][0];
    EXPECT_EQ(car.category, "vehicle.car");
    EXPECT_EQ(car.frame, k);
    Eigen::Vector3d e = sw::test::fixture_ego_pose(c).inverse() * (sw::test::fixture_ego_pose(c + k) *
                                                                   Eigen::Vector3d(10, 0, 0.8));
    EXPECT_TRUE(car.center.isApprox(e, 1e-9));
    EXPECT_NEAR(car.yaw, 0.02 * k, 1e-9);
    EXPECT_EQ(s.boxes[k - 1][1].category, "human.pedestrian.adult");
  }
}

TEST(Temporal, EgoStateTable) {
  TempDir d;
  std::string row = "tokA";
  for (int i = 0; i < 21; ++i) row += "," + std::to_string(i * 0.5);
  sw::test::write_file(d / "es.csv", "token,a0,a1\n# comment\n" + row + "\n\ntokB" + std::string(21, ' ') +
                                         " 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21\n");
  EgoStateTable t = EgoStateTable::load(d / "es.csv");
  EXPECT_EQ(t.size(), 2u);
  EXPECT_FLOAT_EQ(t.at("tokA")[20], 10.0f);
  EXPECT_FLOAT_EQ(t.at("tokB")[0], 1.0f);
  EXPECT_THROW(t.at("tokC"), DataError);
  sw::test::write_file(d / "bad.csv", "tok,1,2,3\n");
  try {
    EgoStateTable::load(d / "bad.csv");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv: line 1: 3 values after the token, expected 21"), std::string::npos);
  }
}

TEST(Temporal, RealScene0916) {
  SW_REQUIRE_REALDATA(shared);
  auto t = NuScenesTables::load(shared + "/realdata/nuScenes-Minimal-Visualization/data", "v1.0-mini-extract");
  int32_t sc = t.find_scene_by_name("scene-0916");
  auto idx = scene_sample_indices(t, sc, {});
  EXPECT_EQ(idx.size(), 41u - 12);
  TemporalSample s = build_temporal_sample(t, t.scenes[sc].samples[5], {});
  EXPECT_TRUE(s.in_index);
  ASSERT_EQ(s.cameras.size(), 30u);
  for (const auto& cf : s.cameras) {
    EXPECT_TRUE(std::filesystem::exists(shared + "/realdata/nuScenes-Minimal-Visualization/data/" + cf.filename))
        << cf.filename;
    EXPECT_EQ(cf.width, 1600);
  }
  // 10 m ahead -> inside CAM_FRONT; 10 m behind -> inside CAM_BACK; neither in the other one
  Eigen::Vector3d f = project(s.cameras[0].ego2img, {10, 0, 1});
  EXPECT_GT(f.z(), 0);
  EXPECT_GT(f.x(), 0);
  EXPECT_LT(f.x(), 1600);
  EXPECT_GT(f.y(), 0);
  EXPECT_LT(f.y(), 900);
  EXPECT_LT(project(s.cameras[3].ego2img, {10, 0, 1}).z(), 0);
  Eigen::Vector3d b = project(s.cameras[3].ego2img, {-10, 0, 1});
  EXPECT_GT(b.z(), 0);
  EXPECT_GT(b.x(), 0);
  EXPECT_LT(b.x(), 1600);
  EXPECT_GT(b.y(), 0);
  EXPECT_LT(b.y(), 900);
  // current frame: the spec's converter path K4 · inv(sensor2lidar) · ego2lidar gives the same matrix, and it
  // is close to K4 · inv(sensor2ego) (the camera's ego pose differs from the LiDAR's by a few ms of motion)
  for (int v = 0; v < 6; ++v) {
    const CameraFrame& cf = s.cameras[v];
    Eigen::Matrix4d k4 = Eigen::Matrix4d::Identity();
    k4.topLeftCorner<3, 3>() = cf.intrinsic;
    Eigen::Matrix4d s2l = s.lidar2ego.inverse() * s.ego2global.inverse() * cf.ego2global * cf.sensor2ego;
    Eigen::Matrix4d ref = k4 * s2l.inverse() * s.lidar2ego.inverse();  // lidar2img · ego2lidar
    EXPECT_TRUE(cf.ego2img.isApprox(ref, 1e-9)) << v;
    Eigen::Matrix4d approx = k4 * cf.sensor2ego.inverse();
    Eigen::Vector3d p = cf.sensor2ego.topLeftCorner<3, 3>() * Eigen::Vector3d(0, 0, 15) +
                        cf.sensor2ego.topRightCorner<3, 1>();  // 15 m along the optical axis
    Eigen::Vector3d u1 = project(cf.ego2img, p), u2 = project(approx, p);
    EXPECT_NEAR(u1.x(), u2.x(), 40) << v;
    EXPECT_NEAR(u1.y(), u2.y(), 10) << v;
  }
  // the trajectory moves forward (LiDAR +y) and the speed is plausible for a parking lot
  double speed = std::hypot(s.ego_state[6], s.ego_state[7]);
  EXPECT_LT(speed, 20.0);
  EXPECT_EQ(s.ego_state[3] + s.ego_state[4] + s.ego_state[5], 1.0);
  EXPECT_FALSE(s.boxes[0].empty());
}
