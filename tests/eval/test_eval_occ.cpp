// eval-occ: prediction folder vs Occ3D GT tree, through the library and the CLI (one folder, and the per-horizon
// layout of `eval --save-predictions` / `infer`); the real Occ3D frame scored against itself.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "data/data_fixtures.h"
#include "io/npz.h"
#include "eval/occ_dir_eval.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using sw::test::TempDir;

constexpr int64_t kV = sw::occ::kGridVoxels;
int64_t vox(int i, int j, int k) { return (int64_t(i) * 200 + j) * 16 + k; }

sw::NpyArray u8_array(const std::vector<uint8_t>& v, std::vector<int64_t> shape = {200, 200, 16}) {
  sw::NpyArray a;
  a.descr = "|u1";
  a.shape = std::move(shape);
  a.data = v;
  a.item_size = 1;
  return a;
}

void write_gt(const std::string& path, const std::vector<uint8_t>& sem, const std::vector<uint8_t>& cam,
              const std::vector<uint8_t>& lidar) {
  fs::create_directories(fs::path(path).parent_path());
  sw::write_npz(path, {{"semantics", u8_array(sem)}, {"mask_lidar", u8_array(lidar)}, {"mask_camera", u8_array(cam)}},
                /*deflate=*/true);
}

void write_pred(const std::string& path, const std::vector<uint8_t>& sem) {
  fs::create_directories(fs::path(path).parent_path());
  sw::write_npz(path, {{"semantics", u8_array(sem)}}, /*deflate=*/false);
}

// GT of token "aaa" (scene-0001): car at (0,0,0) and (0,0,1); camera mask hides (0,0,1); lidar mask all 1.
// prediction: car at (0,0,0) only -> car IoU 1/2, mIoU 50, IoU 50; with the camera mask: 100 / 100.
// GT of token "bbb" (scene-0002): all free, no prediction -> partial overlap.
struct Tree {
  TempDir dir;
  std::string gt, pred;
  Tree() : gt(dir / "gts"), pred(dir / "pred") {
    std::vector<uint8_t> sem(kV, 17), cam(kV, 1), lidar(kV, 1), p(kV, 17);
    sem[vox(0, 0, 0)] = 4;
    sem[vox(0, 0, 1)] = 4;
    cam[vox(0, 0, 1)] = 0;
    p[vox(0, 0, 0)] = 4;
    write_gt(gt + "/scene-0001/aaa/labels.npz", sem, cam, lidar);
    write_gt(gt + "/scene-0002/bbb/labels.npz", std::vector<uint8_t>(kV, 17), cam, lidar);
    write_pred(pred + "/aaa.npz", p);
  }
};

TEST(EvalOcc, ScoresTreeWithAndWithoutMask) {
  Tree t;
  auto r = sw::evaluate_occ_dir(t.pred, t.gt, sw::VisibilityMask::kNone);
  EXPECT_EQ(r.confusion.num_samples(), 1);
  EXPECT_EQ(r.num_gt, 2);
  EXPECT_EQ(r.num_pred, 1);
  ASSERT_EQ(r.gt_without_pred, std::vector<std::string>{"bbb"});
  EXPECT_DOUBLE_EQ(r.confusion.miou(), 0.5);
  EXPECT_DOUBLE_EQ(r.confusion.geometric_iou(), 0.5);
  EXPECT_EQ(r.confusion.at(17, 17), kV - 2);
  auto c = sw::evaluate_occ_dir(t.pred, t.gt, sw::VisibilityMask::kCamera);
  EXPECT_DOUBLE_EQ(c.confusion.miou(), 1.0);
  EXPECT_EQ(c.confusion.at(17, 17), kV - 2);  // (0,0,1) not counted
  EXPECT_EQ(c.confusion.at(4, 17), 0);
  auto l = sw::evaluate_occ_dir(t.pred, t.gt, sw::VisibilityMask::kLidar);
  EXPECT_DOUBLE_EQ(l.confusion.miou(), 0.5);
  const std::string js = sw::occ_result_json(r);
  EXPECT_NE(js.find("\"miou\": 50"), std::string::npos) << js;
  EXPECT_NE(js.find("\"iou\": 50"), std::string::npos) << js;
  EXPECT_NE(js.find("\"car\": 50"), std::string::npos) << js;
  EXPECT_NE(js.find("\"bus\": null"), std::string::npos) << js;  // NaN class
  EXPECT_NE(js.find("\"num_samples\": 1"), std::string::npos) << js;
  EXPECT_NE(js.find("\"num_gt_without_pred\": 1"), std::string::npos) << js;
  EXPECT_NE(js.find("no visibility mask"), std::string::npos) << js;
  EXPECT_EQ(js.find("\"free\""), std::string::npos) << js;  // 17 class names only
}

template <class F>
std::string error_of(F f) {
  return sw::test::error_of<sw::DataError>(f, "<no DataError>");
}

TEST(EvalOcc, BadInputsGiveClearErrors) {
  Tree t;
  // a prediction without GT
  write_pred(t.pred + "/zzz.npz", std::vector<uint8_t>(kV, 17));
  std::string e = error_of([&] { sw::evaluate_occ_dir(t.pred, t.gt); });
  EXPECT_NE(e.find("zzz"), std::string::npos) << e;
  EXPECT_NE(e.find("no GT frame"), std::string::npos) << e;
  fs::remove(t.pred + "/zzz.npz");
  // label out of range
  std::vector<uint8_t> bad(kV, 17);
  bad[5] = 18;
  write_pred(t.pred + "/aaa.npz", bad);
  e = error_of([&] { sw::evaluate_occ_dir(t.pred, t.gt); });
  EXPECT_NE(e.find("aaa.npz"), std::string::npos) << e;
  EXPECT_NE(e.find("found 17 .. 18"), std::string::npos) << e;
  // wrong shape
  sw::write_npz(t.pred + "/aaa.npz", {{"semantics", u8_array(std::vector<uint8_t>(200 * 200 * 8, 17), {200, 200, 8})}});
  e = error_of([&] { sw::evaluate_occ_dir(t.pred, t.gt); });
  EXPECT_NE(e.find("(200, 200, 8)"), std::string::npos) << e;
  // float dtype
  sw::NpyArray f;
  f.descr = "<f4";
  f.shape = {200, 200, 16};
  f.item_size = 4;
  f.data.assign(static_cast<size_t>(kV) * 4, 0);
  sw::write_npz(t.pred + "/aaa.npz", {{"semantics", f}});
  e = error_of([&] { sw::evaluate_occ_dir(t.pred, t.gt); });
  EXPECT_NE(e.find("<f4"), std::string::npos) << e;
  // member missing
  sw::write_npz(t.pred + "/aaa.npz", {{"labels", u8_array(std::vector<uint8_t>(kV, 17))}});
  e = error_of([&] { sw::evaluate_occ_dir(t.pred, t.gt); });
  EXPECT_NE(e.find("semantics"), std::string::npos) << e;
  // missing folders / empty folders
  e = error_of([&] { sw::evaluate_occ_dir(t.dir / "nope", t.gt); });
  EXPECT_NE(e.find("nope"), std::string::npos) << e;
  fs::create_directories(t.dir / "empty");
  e = error_of([&] { sw::evaluate_occ_dir(t.pred, t.dir / "empty"); });
  EXPECT_NE(e.find("labels.npz"), std::string::npos) << e;
  // duplicate GT token in two scenes
  fs::create_directories(t.gt + "/scene-0003/aaa");
  fs::copy_file(t.gt + "/scene-0001/aaa/labels.npz", t.gt + "/scene-0003/aaa/labels.npz");
  e = error_of([&] { sw::index_occ3d_gt(t.gt); });
  EXPECT_NE(e.find("twice"), std::string::npos) << e;
}

TEST(EvalOcc, Int64PredictionsAccepted) {
  Tree t;
  sw::NpyArray a;
  a.descr = "<i8";
  a.shape = {200, 200, 16};
  a.item_size = 8;
  std::vector<int64_t> v(kV, 17);
  v[vox(0, 0, 0)] = 4;
  a.data.resize(static_cast<size_t>(kV) * 8);
  std::memcpy(a.data.data(), v.data(), a.data.size());
  sw::write_npz(t.pred + "/aaa.npz", {{"semantics", a}});
  EXPECT_DOUBLE_EQ(sw::evaluate_occ_dir(t.pred, t.gt).confusion.miou(), 0.5);
}

TEST(EvalOcc, CommandLine) {
  const std::string bin = sw::test::sw_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "sparseworld binary not built at " << bin;
  Tree t;
  const std::string js = t.dir / "m.json", csv = t.dir / "m.csv";
  auto r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + t.gt + " --json " + js + " --csv " +
                         csv + " --split val --checkpoint ck.pt");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| mIoU | 50.00 |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("partial overlap: 1 of 2 GT frames"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("- checkpoint: ck.pt"), std::string::npos) << r.output;
  EXPECT_NE(sw::test::read_file(js).find("\"miou\": 50"), std::string::npos);
  EXPECT_NE(sw::test::read_file(csv).find("mIoU,50.00"), std::string::npos);
  r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + t.gt + " --mask camera");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| mIoU | 100.00 |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("camera visibility mask"), std::string::npos) << r.output;
  r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + (t.dir / "nope"));
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("is not a folder"), std::string::npos) << r.output;
  r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + t.gt + " --mask visible");
  EXPECT_EQ(r.code, 2) << r.output;
}

// The per-horizon layout on the data tests' tables (one scene, key frames s0 .. s11): the GT of frame f has one car
// voxel at (f, 0, 0); <pred>/predictions/<k>/s<c>.npz is the GT of frame c + k, so every horizon scores 100 while
// copying the current frame (disjoint cars) scores 0. Frame 10 + 2 lies past the scene's end.
struct HorizonTree {
  TempDir dir;
  std::string root, gt, pred;
  HorizonTree() : root(dir / "nus"), gt(dir / "nus/gts"), pred(dir / "out") {
    sw::test::write_tiny_tables(root + "/v1.0-test", 12);
    std::vector<uint8_t> cam(kV, 1);
    for (int f = 0; f < 12; ++f) write_gt(gt + "/scene-0001/s" + std::to_string(f) + "/labels.npz", car_at(f), cam, cam);
    for (int k = 0; k <= 2; ++k)
      for (int c : {3, 4, 10})
        if (c + k < 12)
          write_pred(pred + "/predictions/" + std::to_string(k) + "/s" + std::to_string(c) + ".npz", car_at(c + k));
        else
          write_pred(pred + "/predictions/" + std::to_string(k) + "/s" + std::to_string(c) + ".npz", car_at(0));
  }
  static std::vector<uint8_t> car_at(int f) {
    std::vector<uint8_t> sem(kV, 17);
    sem[vox(f, 0, 0)] = 4;
    return sem;
  }
};

TEST(EvalOcc, ScoresEveryHorizonOfAPredictionsFolder) {
  HorizonTree t;
  const sw::OccHorizonFolders layout = sw::find_horizon_folders(t.pred);
  EXPECT_EQ(layout.root, t.pred + "/predictions");
  EXPECT_EQ(layout.offsets, (std::vector<int64_t>{0, 1, 2}));
  EXPECT_EQ(sw::find_horizon_folders(t.pred + "/predictions").offsets, layout.offsets);  // the folder itself
  EXPECT_TRUE(sw::find_horizon_folders(t.gt).offsets.empty());
  const auto tables = sw::NuScenesTables::load(t.root, "v1.0-test", {false});
  const auto r = sw::evaluate_occ_horizons(layout, {0, 1, 2}, t.gt, tables);
  for (int64_t k : {0, 1, 2}) {
    EXPECT_DOUBLE_EQ(r.model.at(k).miou(), 1.0) << k;
    EXPECT_DOUBLE_EQ(r.model.at(k).geometric_iou(), 1.0) << k;
    EXPECT_EQ(r.num_pred.at(k), 3) << k;
  }
  EXPECT_EQ(r.model.at(2).num_samples(), 2);  // s10 + 2 is past the end of the 12-frame scene
  EXPECT_EQ(r.past_scene_end.at(2), 1);
  EXPECT_EQ(r.past_scene_end.at(1), 0);
  ASSERT_TRUE(r.has_copy);
  EXPECT_DOUBLE_EQ(r.copy.at(0).miou(), 1.0);
  EXPECT_DOUBLE_EQ(r.copy.at(1).miou(), 0.0);
  EXPECT_DOUBLE_EQ(r.copy.at(2).geometric_iou(), 0.0);
  const std::string js = sw::occ_horizons_json(r);
  EXPECT_NE(js.find("\"0.5s\": {\"offset\": 1, \"miou\": 100"), std::string::npos) << js;
  EXPECT_NE(js.find("\"num_past_scene_end\": 1"), std::string::npos) << js;
  EXPECT_NE(js.find("\"baseline_copy\": {\"0s\": {\"miou\": 100"), std::string::npos) << js;
  // a GT frame c+k that is missing, and a token the tables do not know
  fs::remove_all(t.gt + "/scene-0001/s6");
  std::string e = error_of([&] { sw::evaluate_occ_horizons(layout, {0, 1, 2}, t.gt, tables); });
  EXPECT_NE(e.find("s4 (frame c+2 = s6)"), std::string::npos) << e;
  write_gt(t.gt + "/scene-0001/s6/labels.npz", HorizonTree::car_at(6), std::vector<uint8_t>(kV, 1),
           std::vector<uint8_t>(kV, 1));
  write_pred(t.pred + "/predictions/1/nope.npz", HorizonTree::car_at(0));
  e = error_of([&] { sw::evaluate_occ_horizons(layout, {1}, t.gt, tables); });
  EXPECT_NE(e.find("not key frames of the nuScenes tables: nope"), std::string::npos) << e;
  // the one-folder reader points at the horizon folders instead of "no files"
  e = error_of([&] { sw::evaluate_occ_dir(t.pred, t.gt); });
  EXPECT_NE(e.find("per-horizon folders"), std::string::npos) << e;
  EXPECT_NE(e.find("predictions/<k>/"), std::string::npos) << e;
}

TEST(EvalOcc, CommandLineScoresEveryHorizon) {
  SW_REQUIRE_CLI();
  const std::string bin = sw::test::sw_bin();
  HorizonTree t;
  const std::string js = t.dir / "h.json", csv = t.dir / "h.csv";
  // --dataroot defaults to the folder above --gt-root, --version to its only v1.0-* folder
  auto r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + t.gt + " --horizons all --json " + js +
                         " --csv " + csv);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| metric (%) | 0 s | 0.5 s | 1 s | Avg. |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("| mIoU | 100.00 | 100.00 | 100.00 | 100.00 |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("| mIoU, copy current frame | 100.00 | 0.00 | 0.00 | 0.00 |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("| mIoU, most frequent class |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("- samples: 0 s: 3, 0.5 s: 3, 1 s: 2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("1 of 3 predictions of 2/ are for a key frame past their scene's end"), std::string::npos)
      << r.output;
  EXPECT_NE(sw::test::read_file(js).find("\"1s\": {\"offset\": 2, \"miou\": 100"), std::string::npos);
  EXPECT_NE(sw::test::read_file(csv).find("baseline_copy/miou,100.00,0.00,0.00,0.00"), std::string::npos);
  // default horizons: eval.horizons (0, 2, 4, 6) that have a folder
  r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + t.gt);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| metric (%) | 0 s | 1 s | Avg. |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("has no folder 4/"), std::string::npos) << r.output;
  // one horizon folder is scored as that horizon (its files are forecasts of key frame c+k), not against c
  r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + "/predictions/1/ --gt-root " + t.gt);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| metric (%) | 0.5 s | Avg. |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("| mIoU | 100.00 | 100.00 |"), std::string::npos) << r.output;
  // the tables cannot be found: a usage error that says why they are needed
  r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + t.gt + " --dataroot " + (t.dir / "none"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("needs the nuScenes tables"), std::string::npos) << r.output;
  r = sw::test::run(bin + " eval-occ --pred-dir " + t.pred + " --gt-root " + t.gt + " --horizons 0,5");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("has no folder 5/ (present: 0, 1, 2)"), std::string::npos) << r.output;
  // an empty folder names the layouts it looked for
  fs::create_directories(t.dir / "empty");
  r = sw::test::run(bin + " eval-occ --pred-dir " + (t.dir / "empty") + " --gt-root " + t.gt);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("predictions/<k>/"), std::string::npos) << r.output;
}

TEST(EvalOcc, RealOcc3DFrameAgainstItself) {
  SW_REQUIRE_REALDATA(shared);
  const std::string gt_root = shared + "/realdata/CVPR2023-3D-Occupancy-Prediction/data";
  const std::string token = "29796060110c4163b07f06eff4af0753";
  const std::string labels = gt_root + "/" + token + "/labels.npz";
  if (!fs::exists(labels)) GTEST_SKIP() << labels << " is absent";
  TempDir dir;
  const sw::Occ3DLabels gt = sw::read_occ3d_labels(labels);
  write_pred(dir / ("pred/" + token + ".npz"), gt.semantics);
  for (const sw::VisibilityMask mask : {sw::VisibilityMask::kNone, sw::VisibilityMask::kCamera, sw::VisibilityMask::kLidar}) {
    auto r = sw::evaluate_occ_dir(dir / "pred", gt_root, mask);
    EXPECT_EQ(r.confusion.num_samples(), 1);
    EXPECT_DOUBLE_EQ(100 * r.confusion.miou(), 100.0) << sw::choice_name(mask);
    EXPECT_DOUBLE_EQ(100 * r.confusion.geometric_iou(), 100.0) << sw::choice_name(mask);
  }
  // a real frame has several classes and many free voxels; an all-free prediction scores IoU 0
  auto none = sw::evaluate_occ_dir(dir / "pred", gt_root);
  int present = 0;
  for (int c = 0; c < 17; ++c) present += !std::isnan(none.confusion.per_class_iou()[c]);
  EXPECT_GE(present, 5);
  write_pred(dir / ("pred/" + token + ".npz"), std::vector<uint8_t>(kV, 17));
  EXPECT_DOUBLE_EQ(sw::evaluate_occ_dir(dir / "pred", gt_root).confusion.geometric_iou(), 0.0);
}

}  // namespace
