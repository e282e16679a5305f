// Occupancy confusion / IoU (docs/data-eval.md §5.2) against hand-computed small cases.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "eval/metric_tables.h"
#include "eval/occ_metrics.h"

namespace {

torch::Tensor labels(std::vector<int64_t> v) { return torch::tensor(v, torch::kUInt8); }

TEST(OccMetrics, ClassNames) {
  EXPECT_STREQ(sw::occ::kLabelNames[0], "others");
  EXPECT_STREQ(sw::occ::kLabelNames[11], "driveable_surface");
  EXPECT_STREQ(sw::occ::kLabelNames[16], "vegetation");
  EXPECT_STREQ(sw::occ::kLabelNames[17], "free");
}

TEST(OccMetrics, HandComputedConfusion) {
  // gt   0 0 1 17 17 4 4  17
  // pred 0 1 1 17 0  4 17 17
  // hist: (0,0) (0,1) (1,1) (17,17)x2 (17,0) (4,4) (4,17)
  sw::OccConfusion c;
  c.add(labels({0, 0, 1, 17, 17, 4, 4, 17}), labels({0, 1, 1, 17, 0, 4, 17, 17}));
  EXPECT_EQ(c.num_samples(), 1);
  EXPECT_EQ(c.at(0, 0), 1);
  EXPECT_EQ(c.at(0, 1), 1);
  EXPECT_EQ(c.at(17, 17), 2);
  EXPECT_EQ(c.at(17, 0), 1);
  EXPECT_EQ(c.at(4, 17), 1);
  const auto iou = c.per_class_iou();
  EXPECT_DOUBLE_EQ(iou[0], 1.0 / 3);  // tp 1, row 2, col 2 -> union 3
  EXPECT_DOUBLE_EQ(iou[1], 0.5);      // tp 1, row 1, col 2
  EXPECT_DOUBLE_EQ(iou[4], 0.5);      // tp 1, row 2, col 1
  EXPECT_DOUBLE_EQ(iou[17], 0.5);     // free: tp 2, row 3, col 3
  for (int k : {2, 3, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16}) EXPECT_TRUE(std::isnan(iou[k])) << k;
  EXPECT_DOUBLE_EQ(c.miou(), (1.0 / 3 + 0.5 + 0.5) / 3);  // 4/9, NaN classes and free excluded
  // occupied: TP = voxels 0,1,2,5 -> 4; FP = voxel 4 (gt free, pred 0); FN = voxel 6 (gt 4, pred free)
  EXPECT_DOUBLE_EQ(c.geometric_iou(), 4.0 / 6);
}

TEST(OccMetrics, MaskExcludesVoxels) {
  // same as above with voxels 4 and 6 masked out: hist (0,0) (0,1) (1,1) (17,17)x2 (4,4)
  sw::OccConfusion c;
  c.add(labels({0, 0, 1, 17, 17, 4, 4, 17}), labels({0, 1, 1, 17, 0, 4, 17, 17}),
        labels({1, 1, 1, 1, 0, 1, 0, 1}));
  const auto iou = c.per_class_iou();
  EXPECT_DOUBLE_EQ(iou[0], 0.5);
  EXPECT_DOUBLE_EQ(iou[1], 0.5);
  EXPECT_DOUBLE_EQ(iou[4], 1.0);
  EXPECT_DOUBLE_EQ(c.miou(), 2.0 / 3);
  EXPECT_DOUBLE_EQ(c.geometric_iou(), 1.0);
  // a mask of bools works the same; an all-zero mask counts nothing but still counts the sample
  sw::OccConfusion d;
  d.add(labels({0, 4}), labels({4, 0}), torch::zeros({2}, torch::kBool));
  EXPECT_EQ(d.num_samples(), 1);
  EXPECT_TRUE(std::isnan(d.miou()));
}

TEST(OccMetrics, AllFreeAndEmptyPrediction) {
  sw::OccConfusion c;
  c.add(torch::full({4, 4, 2}, 17, torch::kUInt8), torch::full({4, 4, 2}, 17, torch::kUInt8));
  EXPECT_TRUE(std::isnan(c.miou()));           // no semantic class anywhere
  EXPECT_TRUE(std::isnan(c.geometric_iou()));  // 0 / 0
  EXPECT_DOUBLE_EQ(c.per_class_iou()[17], 1.0);
  // a class present in GT but never predicted has IoU 0 (not NaN)
  sw::OccConfusion d;
  d.add(labels({2, 2, 17}), labels({17, 17, 17}));
  EXPECT_DOUBLE_EQ(d.per_class_iou()[2], 0.0);
  EXPECT_DOUBLE_EQ(d.miou(), 0.0);
  EXPECT_DOUBLE_EQ(d.geometric_iou(), 0.0);
}

TEST(OccMetrics, DatasetLevelNotPerSampleMean) {
  // A: 4 voxels of car predicted right; B: 1 voxel of car predicted free.
  // dataset level: tp 4, union 5 -> 0.8 (a per-sample mean would give (1 + 0) / 2 = 0.5)
  sw::OccConfusion c;
  c.add(labels({4, 4, 4, 4}), labels({4, 4, 4, 4}));
  c.add(labels({4}), labels({17}));
  EXPECT_EQ(c.num_samples(), 2);
  EXPECT_DOUBLE_EQ(c.per_class_iou()[4], 0.8);
  EXPECT_DOUBLE_EQ(c.miou(), 0.8);
  sw::OccConfusion a, b;
  a.add(labels({4, 4, 4, 4}), labels({4, 4, 4, 4}));
  b.add(labels({4}), labels({17}));
  a.merge(b);
  EXPECT_EQ(a.hist(), c.hist());
  EXPECT_EQ(a.num_samples(), 2);
}

TEST(OccMetrics, RejectsBadInput) {
  sw::OccConfusion c;
  EXPECT_THROW(c.add(labels({0, 1}), labels({0, 1, 2})), sw::DataError);  // shape
  EXPECT_THROW(c.add(labels({0, 18}), labels({0, 1})), sw::DataError);    // gt out of range
  EXPECT_THROW(c.add(labels({0, 1}), labels({0, 200})), sw::DataError);   // pred out of range
  EXPECT_THROW(c.add(torch::zeros({2}), torch::zeros({2})), sw::DataError);  // float labels
  EXPECT_THROW(c.add(labels({0, 1}), labels({0, 1}), labels({1})), sw::DataError);  // mask shape
  try {
    c.add(labels({0, 18}), labels({0, 1}), {}, "token abc");
    FAIL();
  } catch (const sw::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("token abc"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("18"), std::string::npos) << e.what();
  }
  EXPECT_EQ(c.num_samples(), 0);  // nothing was counted by the failed calls
}

TEST(OccMetrics, ForecastHorizonsAndAverage) {
  sw::ForecastOccEvaluator ev;  // offsets 0, 2, 4, 6
  EXPECT_EQ(sw::horizon_label(0), "0 s");
  EXPECT_EQ(sw::horizon_label(2), "1 s");
  EXPECT_EQ(sw::horizon_label(3), "1.5 s");
  EXPECT_EQ(sw::horizon_key(2), "1s");
  EXPECT_EQ(sw::horizon_key(3), "1.5s");
  // 0 s: perfect; 1 s: perfect; 2 s: car IoU 0.5; 3 s: car IoU 0
  ev.add(0, labels({4, 17}), labels({4, 17}));
  ev.add(2, labels({4, 17}), labels({4, 17}));
  ev.add(4, labels({4, 4}), labels({4, 17}));
  ev.add(6, labels({4, 17}), labels({17, 4}));
  EXPECT_DOUBLE_EQ(ev.at(4).miou(), 0.5);
  EXPECT_DOUBLE_EQ(ev.at(6).miou(), 0.0);
  EXPECT_DOUBLE_EQ(ev.average_miou(), 0.5);  // (1 + 0.5 + 0) / 3; the 0 s column is not averaged
  // geometric: 1 s 1.0, 2 s 0.5, 3 s 0 (TP 0, FP 1, FN 1)
  EXPECT_DOUBLE_EQ(ev.average_iou(), 0.5);
  EXPECT_THROW(ev.add(1, labels({4}), labels({4})), sw::Error);
  EXPECT_THROW(sw::ForecastOccEvaluator({0, 2, 2}), sw::Error);

  sw::ReportInfo info{sw::occ_protocol(sw::VisibilityMask::kNone), "val", "abc123", "ckpt.pt"};
  const std::string md = sw::occ_table_markdown(ev, info);
  EXPECT_NE(md.find("Occ3D-nuScenes, no visibility mask, 17-class mIoU"), std::string::npos) << md;
  EXPECT_NE(md.find("| metric (%) | 0 s | 1 s | 2 s | 3 s | Avg. |"), std::string::npos) << md;
  EXPECT_NE(md.find("| mIoU | 100.00 | 100.00 | 50.00 | 0.00 | 50.00 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| car | 100.00 | 100.00 | 50.00 | 0.00 | 50.00 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| bus | nan | nan | nan | nan | nan |"), std::string::npos) << md;
  EXPECT_NE(md.find("- samples: 0 s: 1, 1 s: 1, 2 s: 1, 3 s: 1"), std::string::npos) << md;
  EXPECT_NE(md.find("- config: abc123"), std::string::npos);
  EXPECT_NE(md.find("- checkpoint: ckpt.pt"), std::string::npos);
  EXPECT_NE(md.find("- split: val"), std::string::npos);
  const std::string csv = sw::occ_table_csv(ev, info);
  EXPECT_NE(csv.find("\nmetric,0s,1s,2s,3s,avg\nmIoU,100.00,100.00,50.00,0.00,50.00\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find("iou_car,100.00,100.00,50.00,0.00,50.00\n"), std::string::npos) << csv;
  EXPECT_EQ(csv.rfind("# protocol: Occ3D-nuScenes", 0), 0u) << csv;
  EXPECT_NE(sw::occ_protocol(sw::VisibilityMask::kCamera).find("camera visibility mask"), std::string::npos);
}

TEST(OccMetrics, CurrentFrameOnlyHasNoAverage) {
  sw::ForecastOccEvaluator ev({0});
  ev.add(0, labels({4}), labels({4}));
  EXPECT_TRUE(std::isnan(ev.average_miou()));
  const std::string md = sw::occ_table_markdown(ev, {});
  EXPECT_EQ(md.find("Avg."), std::string::npos) << md;
  EXPECT_NE(md.find("- protocol: -"), std::string::npos) << md;
}

// The trivial baselines from the GT counts: predicting one label at every voxel.
TEST(OccMetrics, ConstantPredictionBaseline) {
  sw::OccConfusion c;
  c.add(labels({4, 4, 4, 0, 17, 17, 17, 17}), labels({17, 17, 17, 17, 17, 17, 17, 17}));
  EXPECT_EQ(c.gt_counts()[4], 3);
  EXPECT_EQ(c.gt_counts()[17], 4);
  EXPECT_EQ(c.most_frequent_gt_class(), 4);
  const sw::OccConfusion car = c.constant_prediction(4);
  EXPECT_EQ(car.num_samples(), 1);
  EXPECT_EQ(car.at(17, 4), 4);
  EXPECT_DOUBLE_EQ(car.per_class_iou()[4], 3.0 / 8);  // union = every voxel
  EXPECT_DOUBLE_EQ(car.miou(), (3.0 / 8 + 0.0) / 2);  // class 0 present in the GT, never predicted
  EXPECT_DOUBLE_EQ(car.geometric_iou(), 0.5);         // 4 occupied of 8
  const sw::OccConfusion free = c.constant_prediction(17);
  EXPECT_DOUBLE_EQ(free.miou(), 0.0);
  EXPECT_DOUBLE_EQ(free.geometric_iou(), 0.0);
  EXPECT_THROW(c.constant_prediction(18), sw::Error);
}

// The forecast table shows the copy-current-frame and most-frequent-class baselines next to the model.
TEST(OccMetrics, TableShowsTheBaselinesNextToTheModel) {
  sw::ForecastOccEvaluator ev({0, 2}), copy({0, 2});
  const auto g0 = labels({4, 4, 17, 17}), g2 = labels({17, 4, 4, 17});
  ev.add(0, g0, g0);
  ev.add(2, g2, g2);
  copy.add(0, g0, g0);
  copy.add(2, g2, g0);  // the current frame against the 1 s GT: car IoU 1/3, occupied IoU 1/3
  const auto baselines = sw::occ_standard_baselines(ev, copy);
  ASSERT_EQ(baselines.size(), 2u);
  const std::string md = sw::occ_table_markdown(ev, {}, baselines);
  const size_t model = md.find("| mIoU | 100.00 | 100.00 | 100.00 |");
  const size_t cp = md.find("| mIoU, copy current frame | 100.00 | 33.33 | 33.33 |");
  const size_t mf = md.find("| mIoU, most frequent class | 50.00 | 50.00 | 50.00 |");
  const size_t iou = md.find("| IoU | 100.00 | 100.00 | 100.00 |");
  ASSERT_NE(model, std::string::npos) << md;
  ASSERT_NE(cp, std::string::npos) << md;
  ASSERT_NE(mf, std::string::npos) << md;
  ASSERT_NE(iou, std::string::npos) << md;
  EXPECT_LT(model, cp);
  EXPECT_LT(cp, mf);
  EXPECT_LT(mf, iou);
  EXPECT_NE(md.find("| IoU, copy current frame | 100.00 | 33.33 | 33.33 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| IoU, most frequent class | 50.00 | 50.00 | 50.00 |"), std::string::npos) << md;
  EXPECT_NE(md.find("- copy current frame: the 0 s prediction scored against the ground truth of every horizon."),
            std::string::npos) << md;
  EXPECT_EQ(md.find("car, copy"), std::string::npos) << md;  // per-class rows stay the model's
  const std::string csv = sw::occ_table_csv(ev, {}, baselines);
  EXPECT_NE(csv.find("\nmIoU,100.00,100.00,100.00\nbaseline_copy/miou,100.00,33.33,33.33\n"
                     "baseline_most_frequent/miou,50.00,50.00,50.00\nIoU,"),
            std::string::npos) << csv;
  // without baselines the table is the model's alone, as before
  EXPECT_EQ(sw::occ_table_markdown(ev, {}).find("copy"), std::string::npos);
}

}  // namespace
