// eval-occ: prediction folder vs Occ3D GT tree, through the library and the CLI; the real Occ3D frame scored
// against itself.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "data/npz.h"
#include "eval/occ_dir_eval.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using sw::test::TempDir;

constexpr int64_t kV = sw::kOccVoxels;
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
  auto r = sw::evaluate_occ_dir(t.pred, t.gt, "none");
  EXPECT_EQ(r.confusion.num_samples(), 1);
  EXPECT_EQ(r.num_gt, 2);
  EXPECT_EQ(r.num_pred, 1);
  ASSERT_EQ(r.gt_without_pred, std::vector<std::string>{"bbb"});
  EXPECT_DOUBLE_EQ(r.confusion.miou(), 0.5);
  EXPECT_DOUBLE_EQ(r.confusion.geometric_iou(), 0.5);
  EXPECT_EQ(r.confusion.at(17, 17), kV - 2);
  auto c = sw::evaluate_occ_dir(t.pred, t.gt, "camera");
  EXPECT_DOUBLE_EQ(c.confusion.miou(), 1.0);
  EXPECT_EQ(c.confusion.at(17, 17), kV - 2);  // (0,0,1) not counted
  EXPECT_EQ(c.confusion.at(4, 17), 0);
  auto l = sw::evaluate_occ_dir(t.pred, t.gt, "lidar");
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

TEST(EvalOcc, RealOcc3DFrameAgainstItself) {
  SW_REQUIRE_REALDATA(shared);
  const std::string gt_root = shared + "/realdata/CVPR2023-3D-Occupancy-Prediction/data";
  const std::string token = "29796060110c4163b07f06eff4af0753";
  const std::string labels = gt_root + "/" + token + "/labels.npz";
  if (!fs::exists(labels)) GTEST_SKIP() << labels << " is absent";
  TempDir dir;
  const sw::Occ3DLabels gt = sw::read_occ3d_labels(labels);
  write_pred(dir / ("pred/" + token + ".npz"), gt.semantics);
  for (const char* mask : {"none", "camera", "lidar"}) {
    auto r = sw::evaluate_occ_dir(dir / "pred", gt_root, mask);
    EXPECT_EQ(r.confusion.num_samples(), 1);
    EXPECT_DOUBLE_EQ(100 * r.confusion.miou(), 100.0) << mask;
    EXPECT_DOUBLE_EQ(100 * r.confusion.geometric_iou(), 100.0) << mask;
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
