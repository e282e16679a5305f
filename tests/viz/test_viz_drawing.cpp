// The viz building blocks on hand-made inputs: BEV column rule and orientation, the Occ3D colour map, PNG and
// GIF round trips (own decoders and Pillow), the projection of a voxel onto a camera image, the BEV figure, the
// planned waypoints of trajectory files in either frame.
#include <torch/torch.h>

#include <Eigen/Dense>
#include <random>
#include <sstream>

#include "core/error.h"
#include "eval/plan_eval.h"
#include "test_util.h"
#include "viz/bev.h"
#include "viz/bev_figure.h"
#include "viz/camera_overlay.h"
#include "viz/canvas.h"
#include "viz/gif.h"
#include "viz/palette.h"
#include "viz/png.h"
#include "viz/visualize.h"

namespace sw::viz {
namespace {

size_t vox(int i, int j, int k) {
  return (size_t(i) * occ::kGridY + j) * occ::kGridZ + k;
}

TEST(VizBev, ColumnTakesTheHighestNonFreeVoxel) {
  std::vector<uint8_t> sem(size_t(occ::kGridX) * occ::kGridY * occ::kGridZ, occ::kFree);
  sem[vox(10, 20, 2)] = 11;  // road below a car
  sem[vox(10, 20, 5)] = 4;
  sem[vox(0, 0, 0)] = 0;     // "others" (label 0) is occupied, not empty
  sem[vox(50, 60, 3)] = 14;  // terrain under vegetation at the top layer
  sem[vox(50, 60, 15)] = 16;
  sem[vox(70, 80, 1)] = 13;  // a lone sidewalk voxel, free above
  const auto bev = bev_labels(sem);
  ASSERT_EQ(bev.size(), 40000u);
  EXPECT_EQ(bev[10 * 200 + 20], 4);
  EXPECT_EQ(bev[0], 0);
  EXPECT_EQ(bev[50 * 200 + 60], 16);
  EXPECT_EQ(bev[70 * 200 + 80], 13);
  EXPECT_EQ(bev[199 * 200 + 199], occ::kFree);
  int free_cols = 0;
  for (auto l : bev) free_cols += l == occ::kFree;
  EXPECT_EQ(free_cols, 40000 - 4);
  EXPECT_THROW(bev_labels(std::vector<uint8_t>(100, 0)), sw::Error);
}

TEST(VizBev, PanelHasXForwardUpAndYLeftLeft) {
  std::vector<uint8_t> bev(40000, occ::kFree);
  bev[10 * 200 + 20] = 4;     // x = -35.8 m (behind), y = -31.8 m (right)
  bev[199 * 200 + 199] = 16;  // x = +39.8 (ahead), y = +39.8 (left): top-left corner
  const Canvas c = render_bev(bev, 2);
  ASSERT_EQ(c.width(), 400);
  ASSERT_EQ(c.height(), 400);
  EXPECT_EQ(c.at(0, 0), (Rgb{0, 175, 0}));
  EXPECT_EQ(c.at(1, 1), (Rgb{0, 175, 0}));
  EXPECT_EQ(c.at(2, 2), (Rgb{255, 255, 255}));
  // cell (i = 10, j = 20) -> column (199 - 20) * 2 = 358, row (199 - 10) * 2 = 378
  EXPECT_EQ(c.at(358, 378), (Rgb{0, 150, 245}));
  EXPECT_EQ(c.at(359, 379), (Rgb{0, 150, 245}));
  EXPECT_EQ(c.at(357, 378), (Rgb{255, 255, 255}));
  // metric mapping: the cell centre of (10, 20) lands in the middle of its 2 x 2 block
  const Eigen::Vector2d p = bev_pixel(-40 + 0.4 * 10.5, -40 + 0.4 * 20.5, 2);
  EXPECT_NEAR(p.x(), 359.0, 1e-9);
  EXPECT_NEAR(p.y(), 379.0, 1e-9);
  EXPECT_NEAR(bev_pixel(0, 0, 1).x(), 100.0, 1e-12);  // the ego origin is the panel centre
}

TEST(VizPalette, StandardOcc3DColourMap) {
  const auto& p = occ_palette();
  EXPECT_EQ(p[0], (Rgb{0, 0, 0}));         // others
  EXPECT_EQ(p[1], (Rgb{255, 120, 50}));    // barrier
  EXPECT_EQ(p[4], (Rgb{0, 150, 245}));     // car
  EXPECT_EQ(p[7], (Rgb{255, 0, 0}));       // pedestrian
  EXPECT_EQ(p[10], (Rgb{160, 32, 240}));   // truck
  EXPECT_EQ(p[11], (Rgb{255, 0, 255}));    // driveable_surface
  EXPECT_EQ(p[12], (Rgb{139, 137, 137}));  // other_flat
  EXPECT_EQ(p[13], (Rgb{75, 0, 75}));      // sidewalk
  EXPECT_EQ(p[15], (Rgb{230, 230, 250}));  // manmade
  EXPECT_EQ(p[16], (Rgb{0, 175, 0}));      // vegetation
  EXPECT_EQ(p[17], (Rgb{255, 255, 255}));  // free
  EXPECT_EQ(occ_label_name(0), "others");
  EXPECT_EQ(occ_label_name(5), "construction_vehicle");
  EXPECT_EQ(occ_label_name(16), "vegetation");
  EXPECT_EQ(occ_colour(200), (Rgb{128, 128, 128}));
  // the GIF table holds every class colour at its label index, so BEV frames are lossless
  for (int l = 0; l < occ::kNumLabels; ++l) EXPECT_EQ(gif_palette()[size_t(l)], p[size_t(l)]) << l;
}

TEST(VizCanvas, TextLinesAndBlend) {
  Canvas c(40, 20, {255, 255, 255});
  c.text(0, 0, "I", {0, 0, 0}, 1);  // 'I' = .###. / ..#.. x5 / .###.
  EXPECT_EQ(c.at(0, 0), (Rgb{255, 255, 255}));
  EXPECT_EQ(c.at(1, 0), (Rgb{0, 0, 0}));
  EXPECT_EQ(c.at(2, 3), (Rgb{0, 0, 0}));
  EXPECT_EQ(c.at(1, 3), (Rgb{255, 255, 255}));
  EXPECT_EQ(Canvas::text_width("now", 2), 36);
  Canvas l(10, 10, {0, 0, 0});
  l.line(0, 5, 10, 5, {255, 0, 0}, 2);  // rows 4 and 5 (centres 4.5, 5.5 within 1 px of y = 5)
  EXPECT_EQ(l.at(3, 4), (Rgb{255, 0, 0}));
  EXPECT_EQ(l.at(3, 5), (Rgb{255, 0, 0}));
  EXPECT_EQ(l.at(3, 3), (Rgb{0, 0, 0}));
  EXPECT_EQ(l.at(3, 6), (Rgb{0, 0, 0}));
  l.blend(0, 0, {200, 100, 51}, 0.5);
  EXPECT_EQ(l.at(0, 0), (Rgb{100, 50, 26}));
}

TEST(VizPng, RoundTripOwnDecoderAndPillow) {
  Canvas c(37, 21);
  std::mt19937 rng(3);
  for (int y = 0; y < c.height(); ++y)
    for (int x = 0; x < c.width(); ++x)
      c.set(x, y, x < 18 ? Rgb{uint8_t(rng()), uint8_t(rng()), uint8_t(rng())} : occ_colour((x + y) % 18));
  const std::string bytes = encode_png(c);
  const Canvas d = decode_png(bytes);
  ASSERT_EQ(d.width(), 37);
  ASSERT_EQ(d.height(), 21);
  EXPECT_EQ(d.rgb(), c.rgb());
  std::string bad = bytes;
  bad[40] ^= 0x55;
  EXPECT_THROW(decode_png(bad), sw::DataError);
  const std::string py = sw::test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no /usr/bin/python3";
  sw::test::TempDir dir;
  write_png(dir / "a.png", c);
  auto r = sw::test::run(py + " -c \"from PIL import Image; im = Image.open('" + (dir / "a.png") +
                         "').convert('RGB'); print(im.size, im.getpixel((5, 7)), im.getpixel((30, 2)))\"");
  if (r.output.find("No module named 'PIL'") != std::string::npos) GTEST_SKIP() << "no Pillow";
  ASSERT_EQ(r.code, 0) << r.output;
  const Rgb a = c.at(5, 7), b = c.at(30, 2);
  std::ostringstream want;
  want << "(37, 21) (" << int(a.r) << ", " << int(a.g) << ", " << int(a.b) << ") (" << int(b.r) << ", " << int(b.g)
       << ", " << int(b.b) << ")";
  EXPECT_EQ(r.output, want.str() + "\n");
}

TEST(VizGif, AnimationDecodesToItsFramesOwnDecoderAndPillow) {
  const int w = 53, h = 31;
  GifWriter g(w, h, 50);
  std::vector<Canvas> frames;
  for (int f = 0; f < 3; ++f) {
    Canvas c(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) c.set(x, y, occ_colour((x / 4 + y / 3 + f) % 18));
    c.set(0, 0, {1, 2, 3});  // not in the table: nearest entry
    frames.push_back(c);
    g.add_frame(c);
  }
  EXPECT_THROW(g.add_frame(Canvas(w + 1, h)), sw::Error);
  const GifImage d = decode_gif(g.bytes());
  EXPECT_EQ(d.width, w);
  EXPECT_EQ(d.height, h);
  ASSERT_EQ(d.frames.size(), 3u);
  EXPECT_TRUE(d.loops);
  for (int f = 0; f < 3; ++f) {
    EXPECT_EQ(d.delays_cs[f], 50);
    for (int y = 0; y < h; ++y)
      for (int x = 1; x < w; ++x)
        ASSERT_EQ(gif_colour(d, d.frames[f][size_t(y) * w + x]), frames[f].at(x, y)) << f << " " << x << " " << y;
    EXPECT_EQ(gif_colour(d, d.frames[f][0]), (Rgb{0, 0, 0}));  // (1, 2, 3) -> black
  }
  const std::string py = sw::test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no /usr/bin/python3";
  sw::test::TempDir dir;
  g.write(dir / "a.gif");
  auto r = sw::test::run(py + " -c \"from PIL import Image, ImageSequence; im = Image.open('" + (dir / "a.gif") +
                         "'); print(im.size, im.n_frames, [f.convert('RGB').getpixel((9, 7)) for f in "
                         "ImageSequence.Iterator(im)])\"");
  if (r.output.find("No module named 'PIL'") != std::string::npos) GTEST_SKIP() << "no Pillow";
  ASSERT_EQ(r.code, 0) << r.output;
  std::ostringstream want;
  want << "(" << w << ", " << h << ") 3 [";
  for (int f = 0; f < 3; ++f) {
    const Rgb c = frames[f].at(9, 7);
    want << (f ? ", " : "") << "(" << int(c.r) << ", " << int(c.g) << ", " << int(c.b) << ")";
  }
  EXPECT_EQ(r.output, want.str() + "]\n");
}

/// A pinhole camera at the ego origin looking along +x (camera x right = -y_ego, y down = -z_ego, z = x_ego).
Eigen::Matrix4d forward_camera(double f, double cx, double cy) {
  Eigen::Matrix4d k4 = Eigen::Matrix4d::Identity();
  k4(0, 0) = f;
  k4(1, 1) = f;
  k4(0, 2) = cx;
  k4(1, 2) = cy;
  Eigen::Matrix4d e2c = Eigen::Matrix4d::Zero();
  e2c(0, 1) = -1;
  e2c(1, 2) = -1;
  e2c(2, 0) = 1;
  e2c(3, 3) = 1;
  return k4 * e2c;
}

TEST(VizCamera, VoxelLandsOnItsProjectedPixelNearOverFar) {
  const Eigen::Matrix4d P = forward_camera(100, 160, 120);
  std::vector<uint8_t> sem(size_t(occ::kGridX) * occ::kGridY * occ::kGridZ, occ::kFree);
  // voxel (125, 100, 2): centre (10.2, 0.2, 0.0) m -> u = 160 - 100 * 0.2 / 10.2 = 158.04, v = 120,
  // side 0.4 * 100 / 10.2 = 3.92 -> a 4 x 4 square over columns 156..159, rows 118..121
  sem[vox(125, 100, 2)] = 4;
  sem[vox(50, 100, 2)] = 7;  // x = -19.8: behind the camera, skipped
  Canvas img(320, 240, {0, 0, 0});
  EXPECT_EQ(overlay_occupancy(img, P, sem), 1);
  const Rgb car_half{0, 75, 123};  // (0, 150, 245) at alpha 0.5 over black
  EXPECT_EQ(img.at(158, 120), car_half);
  EXPECT_EQ(img.at(156, 118), car_half);
  EXPECT_EQ(img.at(159, 121), car_half);
  EXPECT_EQ(img.at(155, 120), (Rgb{0, 0, 0}));
  EXPECT_EQ(img.at(160, 120), (Rgb{0, 0, 0}));
  EXPECT_EQ(img.at(158, 122), (Rgb{0, 0, 0}));
  // a far pedestrian voxel on the same ray region: drawn first, the near car blends over it
  sem[vox(150, 100, 2)] =
      7;  // centre (20.2, 0.2, 0): u = 159.01, side 1.98 -> 2 x 2 at columns 158..159, rows 119..120
  Canvas img2(320, 240, {0, 0, 0});
  EXPECT_EQ(overlay_occupancy(img2, P, sem), 2);
  // pedestrian (255, 0, 0) at 0.5 -> (128, 0, 0); then car at 0.5 over it
  EXPECT_EQ(img2.at(158, 120), (Rgb{64, 75, 123}));
  EXPECT_EQ(img2.at(156, 120), car_half);
  // scale_projection: the same voxel in a half-size image lands at half the coordinates
  Canvas half(160, 120, {0, 0, 0});
  std::vector<uint8_t> one(size_t(occ::kGridX) * occ::kGridY * occ::kGridZ, occ::kFree);
  one[vox(125, 100, 2)] = 4;
  overlay_occupancy(half, scale_projection(P, 0.5, 0.5), one);
  EXPECT_EQ(half.at(79, 60), car_half);  // u = 79.02, v = 60, side 1.96 -> 2 x 2 at 78..79, 59..60
  EXPECT_EQ(half.at(77, 60), (Rgb{0, 0, 0}));
}

TEST(VizFigure, PredictionAndGtRowsAreIdenticalForIdenticalGridsAndTrajectoriesAreDrawn) {
  std::vector<uint8_t> bev(40000, occ::kFree);
  for (int i = 90; i < 110; ++i) bev[size_t(i) * 200 + 150] = 11;
  BevFigureInput in;
  in.title = "test";
  for (int k = 0; k < 3; ++k) {
    in.horizon_labels.push_back(horizon_title(k));
    in.pred_bev.push_back(bev);
    in.gt_bev.push_back(bev);
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m(0, 3) = -2.0 * k;  // the ego moves 2 m forward per step
    in.cur2frame.push_back(m);
  }
  in.gt_traj = {{1, 0}, {3, 0}, {5, 0}};
  in.pred_traj = {{1, 0}, {3, 5}, {5, 10}};
  EXPECT_EQ(horizon_title(0), "now");
  EXPECT_EQ(horizon_title(1), "+0.5 s");
  EXPECT_EQ(horizon_title(6), "+3.0 s");
  const int scale = 1;
  const Canvas fig = render_bev_figure(in, scale);
  const BevFigureLayout L = bev_figure_layout(3, scale);
  ASSERT_EQ(fig.width(), L.width);
  ASSERT_EQ(fig.height(), L.height);
  auto panel_equal = [&](const Canvas& f, int col) {
    for (int y = 0; y < L.panel; ++y)
      for (int x = 0; x < L.panel; ++x)
        if (f.at(L.panel_x(col) + x, L.panel_y(0) + y) != f.at(L.panel_x(col) + x, L.panel_y(1) + y)) return false;
    return true;
  };
  for (int c = 0; c < 3; ++c) EXPECT_TRUE(panel_equal(fig, c)) << c;
  // the road cells: i = 90..109, j = 150 -> column 49 of the panel
  EXPECT_EQ(fig.at(L.panel_x(0) + 49, L.panel_y(1) + 199 - 95), (Rgb{255, 0, 255}));
  // in column 2 (frame moved 4 m forward) the GT waypoint (5, 0) is at x = 1 m: pixel (100, 97.5); the planned
  // one (5, 10) -> x = 1, y = 10: pixel (75, 97.5)
  const Eigen::Vector2d g = bev_pixel(1, 0, scale), p = bev_pixel(1, 10, scale);
  EXPECT_EQ(fig.at(L.panel_x(2) + int(g.x()), L.panel_y(0) + int(g.y())), kGtTrajColour);
  EXPECT_EQ(fig.at(L.panel_x(2) + int(p.x()), L.panel_y(1) + int(p.y())), kPredTrajColour);
  // a different GT grid changes the GT row only
  in.gt_bev[1][100 * 200 + 20] = 4;
  const Canvas fig2 = render_bev_figure(in, scale);
  EXPECT_TRUE(panel_equal(fig2, 0));
  EXPECT_FALSE(panel_equal(fig2, 1));
  EXPECT_EQ(fig2.at(L.panel_x(1) + 199 - 20, L.panel_y(1) + 199 - 100), (Rgb{0, 150, 245}));
  // a missing GT frame is a grey panel
  in.gt_bev[2].clear();
  const Canvas fig3 = render_bev_figure(in, scale);
  EXPECT_EQ(fig3.at(L.panel_x(2) + 5, L.panel_y(1) + 5), kMissingPanel);
}

// visualize draws a plan in the sample's ego frame whatever frame its file names: a LiDAR-frame file, the same
// plan written in the ego frame, and a header-less file (what eval and infer wrote before the header: ego frame)
// give the same waypoints and the same picture; the LiDAR numbers drawn as ego positions would be another one.
TEST(VizTrajectories, LidarAndEgoFrameFilesDrawTheSamePlan) {
  // nuScenes-like mounting: LiDAR x right = ego -y, LiDAR y forward = ego x, 0.9 m ahead, 1.8 m up
  Eigen::Matrix4d lidar2ego;
  lidar2ego << 0, 1, 0, 0.9, -1, 0, 0, 0, 0, 0, 1, 1.8, 0, 0, 0, 1;
  const torch::Tensor lidar =
      torch::tensor({1.f, 10.f, -2.f, 0.f, 0.5f, 3.f, 1.f, 6.f, 2.5f, 9.f, 4.f, 12.f}).view({6, 2});
  const torch::Tensor ego = plan_lidar_to_ego(lidar, lidar2ego);
  test::TempDir d;
  write_plan_file(d / "lidar.json", {{"tok", lidar}}, PlanFrame::kLidar);
  write_plan_file(d / "ego.json", {{"tok", ego}}, PlanFrame::kEgo);
  std::ostringstream old;
  old.precision(9);
  old << "{\"tok\": [";
  for (int64_t s = 0; s < 6; ++s)
    old << (s ? ", " : "") << "[" << ego[s][0].item<float>() << ", " << ego[s][1].item<float>() << "]";
  old << "]}\n";
  test::write_file(d / "old.json", old.str());

  const PlanFile fl = read_planned_trajectories(d / "lidar.json");
  const PlanFile fe = read_planned_trajectories(d / "ego.json");
  const PlanFile fo = read_planned_trajectories(d / "old.json");
  EXPECT_EQ(fl.frame, PlanFrame::kLidar);
  EXPECT_EQ(fe.frame, PlanFrame::kEgo);
  EXPECT_EQ(fo.frame, PlanFrame::kEgo);
  const auto wl = planned_waypoints_ego(fl.waypoints.at("tok"), fl.frame, lidar2ego);
  const auto we = planned_waypoints_ego(fe.waypoints.at("tok"), fe.frame, lidar2ego);
  const auto wo = planned_waypoints_ego(fo.waypoints.at("tok"), fo.frame, lidar2ego);
  ASSERT_EQ(wl.size(), 6u);
  EXPECT_NEAR(wl[0].x(), 10.9, 1e-5);  // LiDAR (1, 10) -> ego (10 + 0.9, -1)
  EXPECT_NEAR(wl[0].y(), -1.0, 1e-5);
  EXPECT_NEAR(wl[1].x(), 0.9, 1e-5);  // LiDAR (-2, 0) -> ego (0.9, 2)
  EXPECT_NEAR(wl[1].y(), 2.0, 1e-5);
  EXPECT_EQ(wl, we);
  EXPECT_EQ(wl, wo);
  EXPECT_THROW(planned_waypoints_ego(lidar, PlanFrame::kUnknown, lidar2ego), Error);

  auto picture = [&](const std::vector<Eigen::Vector2d>& wp) {
    BevFigureInput in;
    in.title = "plan";
    in.horizon_labels = {horizon_title(0)};
    in.pred_bev = {std::vector<uint8_t>(40000, occ::kFree)};
    in.gt_bev = in.pred_bev;
    in.cur2frame = {Eigen::Matrix4d::Identity()};
    in.pred_traj = {{0.9, 0.0}};  // the LiDAR origin, then the waypoints (as visualize draws them)
    in.pred_traj.insert(in.pred_traj.end(), wp.begin(), wp.end());
    return render_bev_figure(in, 1).rgb();
  };
  const auto drawn = picture(wl);
  EXPECT_TRUE(drawn == picture(we));
  EXPECT_TRUE(drawn == picture(wo));
  std::vector<Eigen::Vector2d> raw;
  for (int64_t s = 0; s < 6; ++s) raw.emplace_back(lidar[s][0].item<float>(), lidar[s][1].item<float>());
  EXPECT_FALSE(drawn == picture(raw));
}

}  // namespace
}  // namespace sw::viz
