// `sparseworld visualize` end to end on a tiny synthetic drive (written by `sparseworld synth` into a TempDir):
// fake predictions = the GT grids copied into the prediction-folder contract and the GT waypoints (in the ego
// frame, as the contract has them) as the plan, so every prediction panel must equal its GT panel pixel for
// pixel; the GIF must decode to one frame per sample.
#include <Eigen/Dense>
#include <fstream>
#include <iomanip>

#include "core/error.h"
#include "io/npz.h"
#include "data/nuscenes_tables.h"
#include "data/temporal.h"
#include "test_util.h"
#include "viz/bev.h"
#include "viz/bev_figure.h"
#include "viz/gif.h"
#include "viz/palette.h"
#include "viz/png.h"
#include "viz/visualize.h"

namespace sw::viz {
namespace {

namespace fs = std::filesystem;

struct FakeRun {
  std::vector<std::string> tokens;                  // samples with predictions, drive order
  std::vector<Eigen::Vector2d> first_waypoint_ego;  // P_{c+1} in the current ego frame (x forward, y left)
  std::string scene;
};

/// predictions/<k>/<token>.npz = GT of key frame c+k (k = 0..6) for the first `n` frames, trajectories.json = GT.
FakeRun write_fake_predictions(const std::string& data, const std::string& pred, int n) {
  const NuScenesTables t = NuScenesTables::load(data, "v1.0-synth");
  FakeRun run;
  const NuScene& sc = t.scenes.at(0);
  run.scene = sc.name;
  fs::create_directories(pred);
  std::ofstream js(pred + "/trajectories.json");
  js << std::setprecision(9) << "{";
  TemporalOptions to;
  for (int f = 0; f < n; ++f) {
    const int32_t c = sc.samples.at(size_t(f));
    const TemporalSample ts = build_temporal_sample(t, c, to);
    run.tokens.push_back(ts.token);
    const Eigen::Vector4d w = ts.lidar2ego * Eigen::Vector4d(ts.waypoints[0].x(), ts.waypoints[0].y(), 0, 1);
    run.first_waypoint_ego.emplace_back(w.x(), w.y());
    for (int k = 0; k <= 6; ++k) {
      const std::string src_tok = k == 0 ? ts.token : ts.future_tokens[size_t(k - 1)];
      const auto l = read_occ3d_labels(data + "/gts/" + sc.name + "/" + src_tok + "/labels.npz", false);
      NpyArray a;
      a.descr = "|u1";
      a.shape = {200, 200, 16};
      a.data = l.semantics;
      fs::create_directories(pred + "/predictions/" + std::to_string(k));
      write_npz(pred + "/predictions/" + std::to_string(k) + "/" + ts.token + ".npz", {{"semantics", a}});
    }
    js << (f ? ",\n" : "\n") << "\"" << ts.token << "\": [";
    for (int s = 0; s < 6; ++s) {  // the contract: current ego frame
      const Eigen::Vector2d& w = ts.waypoints[size_t(s)];
      const Eigen::Vector4d e = ts.lidar2ego * Eigen::Vector4d(w.x(), w.y(), 0, 1);
      js << (s ? ", " : "") << "[" << e.x() << ", " << e.y() << "]";
    }
    js << "]";
  }
  js << "\n}\n";
  EXPECT_TRUE(js.good());
  return run;
}

TEST(VizCli, PicturesOfASyntheticDrivePredictionEqualsGt) {
  if (!fs::exists(sw::test::sw_bin())) GTEST_SKIP() << "sparseworld binary not built";
  sw::test::TempDir dir;
  const std::string data = dir / "synth", pred = dir / "pred", out = dir / "pics";
  auto g = sw::test::run(sw::test::sw_bin() + " synth --out " + data +
                         " --scenes 1 --samples-per-scene 13 --image-size 96x54 --seed 3 --threads 2");
  ASSERT_EQ(g.code, 0) << g.output;
  const int n = 3;  // frames 0..2 all have 6 real future frames (13 samples)
  const FakeRun fake = write_fake_predictions(data, pred, n);

  auto r = sw::test::run(sw::test::sw_bin() + " visualize --pred " + pred + " --dataroot " + data + " --out " + out +
                         " --scale 1 --camera-width 96");
  ASSERT_EQ(r.code, 0) << r.output;
  const BevFigureLayout L = bev_figure_layout(7, 1);
  for (size_t si = 0; si < fake.tokens.size(); ++si) {
    const std::string& tok = fake.tokens[si];
    const std::string bev = out + "/" + fake.scene + "/" + tok + "_bev.png";
    const std::string cams = out + "/" + fake.scene + "/" + tok + "_cameras.png";
    EXPECT_NE(r.output.find(bev), std::string::npos) << "path printed";
    EXPECT_NE(r.output.find(cams), std::string::npos);
    const Canvas fig = read_png(bev);
    ASSERT_EQ(fig.width(), L.width);
    ASSERT_EQ(fig.height(), L.height);
    for (int c = 0; c < 7; ++c) {
      int64_t diff = 0, non_white = 0;
      for (int y = 0; y < L.panel; ++y)
        for (int x = 0; x < L.panel; ++x) {
          const Rgb p = fig.at(L.panel_x(c) + x, L.panel_y(0) + y), q = fig.at(L.panel_x(c) + x, L.panel_y(1) + y);
          diff += p != q;
          non_white += q != Rgb{255, 255, 255};
        }
      EXPECT_EQ(diff, 0) << tok << " column " << c;
      EXPECT_GT(non_white, 5000) << "the GT panel shows the synthetic world";  // road, buildings, ...
    }
    // the planned path (= GT path, drawn on top of it) passes the first waypoint in the "now" panels
    const Eigen::Vector2d wp = bev_pixel(fake.first_waypoint_ego[si].x(), fake.first_waypoint_ego[si].y(), 1);
    EXPECT_EQ(fig.at(L.panel_x(0) + int(wp.x()), L.panel_y(0) + int(wp.y())), kPredTrajColour);
    EXPECT_EQ(fig.at(L.panel_x(0) + int(wp.x()), L.panel_y(1) + int(wp.y())), kPredTrajColour);
    const Canvas cam = read_png(cams);
    EXPECT_GT(cam.width(), 3 * 96);
    EXPECT_GT(cam.height(), 2 * 54);
  }
  const std::string gif = out + "/" + fake.scene + "/drive.gif";
  ASSERT_TRUE(fs::exists(gif));
  const GifImage d = decode_gif(read_file_bytes(gif), gif);
  EXPECT_EQ(d.width, L.width);
  EXPECT_EQ(d.height, L.height);
  ASSERT_EQ(d.frames.size(), size_t(n));
  // GIF frame 0 = the first BEV picture, losslessly (class and overlay colours are palette entries)
  const Canvas first = read_png(out + "/" + fake.scene + "/" + fake.tokens[0] + "_bev.png");
  int64_t gif_diff = 0;
  for (int y = 0; y < L.height; ++y)
    for (int x = 0; x < L.width; ++x) gif_diff += gif_colour(d, d.frames[0][size_t(y) * L.width + x]) != first.at(x, y);
  EXPECT_EQ(gif_diff, 0);

  // a folder that does not follow the contract is a clear error naming it
  auto bad = sw::test::run(sw::test::sw_bin() + " visualize --pred " + data + " --dataroot " + data + " --out " + out);
  EXPECT_EQ(bad.code, 1) << bad.output;
  EXPECT_NE(bad.output.find("has no predictions/0/"), std::string::npos) << bad.output;
}

TEST(VizCli, VersionIsTheOnlyTableFolder) {
  // --version resolves as in every command (sw::resolve_table_version): a data root without tables is a data
  // error (exit 1), several table folders and no --version a usage error (exit 2); both name what is there
  if (!fs::exists(sw::test::sw_bin())) GTEST_SKIP() << "sparseworld binary not built";
  sw::test::TempDir dir;
  const std::string cmd = sw::test::sw_bin() + " visualize --pred " + (dir / "pred") + " --out " + (dir / "pics") +
                          " --dataroot ";
  auto none = sw::test::run(cmd + dir.path.string());
  EXPECT_EQ(none.code, 1) << none.output;
  EXPECT_NE(none.output.find("has no nuScenes table folder"), std::string::npos) << none.output;
  auto absent = sw::test::run(cmd + (dir / "absent"));
  EXPECT_EQ(absent.code, 1) << absent.output;
  EXPECT_NE(absent.output.find("is not a folder"), std::string::npos) << absent.output;
  fs::create_directories(dir / "v1.0-mini");
  fs::create_directories(dir / "v1.0-test");
  auto two = sw::test::run(cmd + dir.path.string());
  EXPECT_EQ(two.code, 2) << two.output;
  EXPECT_NE(two.output.find("v1.0-mini, v1.0-test): pass --version"), std::string::npos) << two.output;
  auto named = sw::test::run(cmd + dir.path.string() + " --version v1.0-trainval");
  EXPECT_EQ(named.code, 1) << named.output;
  EXPECT_NE(named.output.find("has v1.0-mini, v1.0-test"), std::string::npos) << named.output;
}

}  // namespace
}  // namespace sw::viz
