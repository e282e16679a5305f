// Learning curves: reading the trainer's JSONL log, smoothing, and the PNG (OpenCV builds).
#include "train/plot.h"

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/strings.h"
#include "test_util.h"

#ifdef SW_HAVE_OPENCV
#include <opencv2/imgcodecs.hpp>
#endif

namespace sw {
namespace {

std::string sample_log() {
  std::string s;
  for (int step = 1; step <= 40; ++step) {
    const double total = 30.0 * std::exp(-step / 15.0) + 2;
    s += "{\"kind\":\"train\",\"step\":" + std::to_string(step) + ",\"epoch\":" + std::to_string(step / 10) +
         ",\"train/loss/d0.loss_pts\":" + std::to_string(total * 0.5) + ",\"train/loss/d0.loss_cls\":" +
         std::to_string(total * 0.3) + ",\"train/loss/loss_traj_1\":" + std::to_string(total * 0.2) +
         (step > 20 ? ",\"train/loss/fu1.loss_pts\":1.5" : "") + ",\"train/loss/total\":" + std::to_string(total) +
         ",\"train/lr\":" + std::to_string(1e-3 * step / 40) + "}\n";
    if (step % 20 == 0)
      s += "{\"kind\":\"eval\",\"step\":" + std::to_string(step) + ",\"epoch\":1,\"eval/miou/0s\":" +
           std::to_string(0.1 * step / 20) + ",\"eval/iou/0s\":0.4,\"eval/baseline_copy/miou/1s\":0.05}\n";
  }
  s += "{\"kind\":\"train\",\"step\":41,\"epoch\":4,\"train/loss/total\":null}\n\n";
  return s;
}

TEST(Plot, ReadsCurvesFromTheLog) {
  test::TempDir d;
  const std::string log = d / "metrics.jsonl";
  test::write_file(log, sample_log());
  auto train = read_log_curves(log, "train");
  ASSERT_EQ(train.count("train/loss/total"), 1u);
  EXPECT_EQ(train.at("train/loss/total").x.size(), 40u);  // the null value is skipped
  EXPECT_DOUBLE_EQ(train.at("train/loss/total").x[3], 4.0);
  EXPECT_NEAR(train.at("train/loss/total").y[0], 30.0 * std::exp(-1 / 15.0) + 2, 1e-5);
  EXPECT_EQ(train.at("train/loss/fu1.loss_pts").x.front(), 21.0);
  EXPECT_EQ(train.count("step"), 0u);
  EXPECT_EQ(train.count("epoch"), 0u);
  auto eval = read_log_curves(log, "eval");
  ASSERT_EQ(eval.size(), 3u);
  EXPECT_EQ(eval.at("eval/miou/0s").x, (std::vector<double>{20, 40}));
  EXPECT_NEAR(eval.at("eval/miou/0s").y[1], 0.2, 1e-9);

  test::write_file(d / "bad.jsonl", "{\"kind\":\"train\",\"step\":1}\n[1,2]\n");
  try {
    read_log_curves(d / "bad.jsonl", "train");
    FAIL() << "expected a DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.jsonl:2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_log_curves(d / "none.jsonl", "train"), DataError);
}

/// sample_log()'s training lines and two evaluations as an older trainer wrote them (`percent` false: scores as
/// fractions, no "units") or as the trainer writes them now (percent, with the "units" object); `which` picks the
/// evaluations written (1 = the first, 2 = the second, 3 = both); `train_lines` false leaves the training lines out
/// (the second part of a continued log). The values are exact in binary.
std::string log_with_evaluations(bool percent, int which = 3, bool train_lines = true) {
  std::string s;
  std::istringstream in(sample_log());
  for (std::string line; std::getline(in, line);)
    if (train_lines && !line.empty() && line.find("\"kind\":\"eval\"") == std::string::npos) s += line + "\n";
  const double scale = percent ? 100 : 1;
  for (int i = 1; i <= 2; ++i) {
    if (!(which & i)) continue;
    s += "{\"kind\":\"eval\",\"step\":" + std::to_string(20 * i) + ",\"epoch\":" + std::to_string(i);
    if (percent)
      s += ",\"units\":{\"eval/iou/0s\":\"percent\",\"eval/miou/0s\":\"percent\",\"eval/plan/l2_stp3/1s\":\"m\"}";
    s += ",\"eval/iou/0s\":" + format_double(scale * 0.25 * i) + ",\"eval/miou/0s\":" +
         format_double(scale * 0.0625 * i) + ",\"eval/plan/l2_stp3/1s\":" + format_double(1.5 / i) + "}\n";
  }
  return s;
}

// The trainer's eval lines are in percent with a "units" object; older logs (fractions, no "units") still plot
// in percent: an old log, a new one and one continued after the change (one line of each) draw the same picture.
TEST(Plot, EvaluationsInFractionsAndInPercentDrawTheSameCurves) {
  test::TempDir d;
  test::write_file(d / "old.jsonl", log_with_evaluations(false));
  test::write_file(d / "new.jsonl", log_with_evaluations(true));
  test::write_file(d / "mixed.jsonl", log_with_evaluations(false, 1) + log_with_evaluations(true, 2, false));
  // read_log_curves gives the values as written
  auto eval = read_log_curves(d / "new.jsonl", "eval");
  EXPECT_EQ(eval.at("eval/miou/0s").y, (std::vector<double>{6.25, 12.5}));
  EXPECT_EQ(eval.at("eval/plan/l2_stp3/1s").y, (std::vector<double>{1.5, 0.75}));
  EXPECT_EQ(eval.count("units"), 0u);
  if (!plot_available()) GTEST_SKIP() << "built without OpenCV";
  PlotOptions o;
  o.width = 900;
  o.panel_height = 200;
  for (const char* name : {"old", "new", "mixed"}) {
    auto titles = plot_learning_curves(d / (std::string(name) + ".jsonl"), d / (std::string(name) + ".png"), o);
    ASSERT_EQ(titles.size(), 4u) << name;
    EXPECT_EQ(titles[3], "evaluation on the held-out split") << name;
  }
  const std::string old_png = test::read_file(d / "old.png");
  EXPECT_GT(old_png.size(), 1000u);
  EXPECT_TRUE(old_png == test::read_file(d / "new.png")) << "percent values drawn differently from fractions";
  EXPECT_TRUE(old_png == test::read_file(d / "mixed.png")) << "a continued log is not drawn as one curve";
  // and the percent values are not scaled again: an old log holding 100x the scores draws another picture
  std::string inflated = log_with_evaluations(true);
  for (size_t p; (p = inflated.find(",\"units\":{")) != std::string::npos;)
    inflated.erase(p, inflated.find('}', p) + 1 - p);
  test::write_file(d / "inflated.jsonl", inflated);
  plot_learning_curves(d / "inflated.jsonl", d / "inflated.png", o);
  EXPECT_FALSE(old_png == test::read_file(d / "inflated.png"));
}

TEST(Plot, SmoothsWithACentredWindow) {
  Curve c;
  c.x = {0, 1, 2, 3, 4};
  c.y = {0, 3, 6, 3, 0};
  Curve s = smooth_curve(c, 3);
  ASSERT_EQ(s.y.size(), 5u);
  EXPECT_DOUBLE_EQ(s.y[0], 1.5);  // (0 + 3) / 2 at the edge
  EXPECT_DOUBLE_EQ(s.y[1], 3.0);
  EXPECT_DOUBLE_EQ(s.y[2], 4.0);
  EXPECT_DOUBLE_EQ(s.y[4], 1.5);
  EXPECT_EQ(smooth_curve(c, 1).y, c.y);
}

TEST(Plot, DrawsThePanels) {
  test::TempDir d;
  const std::string log = d / "metrics.jsonl", png = d / "curves.png";
  test::write_file(log, sample_log());
  if (!plot_available()) {
    EXPECT_THROW(plot_learning_curves(log, png), Error);
    GTEST_SKIP() << "built without OpenCV";
  }
  PlotOptions o;
  o.width = 900;
  o.panel_height = 200;
  auto titles = plot_learning_curves(log, png, o);
  ASSERT_EQ(titles.size(), 4u);
  EXPECT_EQ(titles[0], "training loss (total)");
  EXPECT_EQ(titles[3], "evaluation on the held-out split");
#ifdef SW_HAVE_OPENCV
  cv::Mat img = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 900);
  EXPECT_EQ(img.rows, 800);
  // the total-loss curve colour (BGR 180, 119, 31, up to anti-aliasing) appears in panel 1 and nowhere in the lr panel
  auto count_colour = [&](int row0, int row1) {
    int n = 0;
    for (int y = row0; y < row1; ++y)
      for (int x = 0; x < img.cols; ++x) {
        const auto& p = img.at<cv::Vec3b>(y, x);
        n += std::abs(p[0] - 180) + std::abs(p[1] - 119) + std::abs(p[2] - 31) < 30;  // anti-aliased edges
      }
    return n;
  };
  EXPECT_GT(count_colour(0, 200), 100);
  EXPECT_EQ(count_colour(400, 600), 0);
#endif
  // a log without train lines is an error naming the file
  test::write_file(d / "empty.jsonl", "{\"kind\":\"eval\",\"step\":1,\"eval/miou/0s\":0.1}\n");
  EXPECT_THROW(plot_learning_curves(d / "empty.jsonl", png), DataError);
}

// A log as the trainer writes it with epoch lines: 10 steps per epoch, finetuning from the third epoch (step 20),
// one more forecast step in the fourth (step 30).
std::string log_with_epoch_lines(bool finetune) {
  std::string s;
  for (int epoch = 1; epoch <= 4; ++epoch) {
    const bool ft = finetune && epoch >= 3;
    const int k = ft ? epoch - 2 : 1;
    s += "{\"kind\":\"epoch\",\"step\":" + std::to_string((epoch - 1) * 10) + ",\"epoch\":" + std::to_string(epoch) +
         ",\"phase\":\"" + (ft ? "finetune" : "pretrain") + "\",\"forecast_steps\":" + std::to_string(k) +
         ",\"traj_steps\":" + std::to_string(ft ? k + 1 : 1) + "}\n";
    for (int i = 1; i <= 10; ++i) {
      const int step = (epoch - 1) * 10 + i;
      const double total = 10.0 / step + (ft ? 5.0 : 0.0);  // the sum rises where the forecast terms join
      s += "{\"kind\":\"train\",\"step\":" + std::to_string(step) + ",\"epoch\":" + std::to_string(epoch) +
           ",\"train/loss/fu1.loss_pts\":" + (ft ? "5" : "0") + ",\"train/loss/total\":" + std::to_string(total) +
           ",\"train/lr\":0.001}\n";
    }
  }
  return s;
}

TEST(Plot, ReadsWhereThePhaseChanges) {
  test::TempDir d;
  test::write_file(d / "m.jsonl", log_with_epoch_lines(true));
  auto marks = read_phase_marks(d / "m.jsonl");
  ASSERT_EQ(marks.size(), 2u);
  EXPECT_DOUBLE_EQ(marks[0].step, 20.0);
  EXPECT_EQ(marks[0].label, "finetune: forecast terms added");
  EXPECT_TRUE(marks[0].major);
  EXPECT_DOUBLE_EQ(marks[1].step, 30.0);
  EXPECT_EQ(marks[1].label, "K=2");
  EXPECT_FALSE(marks[1].major);
  // the epoch lines are not curves
  EXPECT_EQ(read_log_curves(d / "m.jsonl", "train").count("forecast_steps"), 0u);
  // pretraining only: nothing to mark
  test::write_file(d / "p.jsonl", log_with_epoch_lines(false));
  EXPECT_TRUE(read_phase_marks(d / "p.jsonl").empty());
  // a log without epoch lines: the last logged step before the forecast terms turn non-zero
  test::write_file(d / "old.jsonl", sample_log());
  marks = read_phase_marks(d / "old.jsonl");
  ASSERT_EQ(marks.size(), 1u);
  EXPECT_DOUBLE_EQ(marks[0].step, 20.0);
  EXPECT_TRUE(marks[0].major);
}

TEST(Plot, MarksTheStartOfFinetuning) {
  if (!plot_available()) GTEST_SKIP() << "built without OpenCV";
#ifdef SW_HAVE_OPENCV
  test::TempDir d;
  PlotOptions o;
  o.width = 900;
  o.panel_height = 200;
  // pixels of the marker's colour (BGR 90, 30, 150, up to anti-aliasing)
  auto marker_pixels = [](const cv::Mat& img, int x0, int x1) {
    int n = 0;
    for (int y = 0; y < img.rows; ++y)
      for (int x = x0; x < x1; ++x) {
        const auto& p = img.at<cv::Vec3b>(y, x);
        n += std::abs(p[0] - 90) + std::abs(p[1] - 30) + std::abs(p[2] - 150) < 30;
      }
    return n;
  };
  test::write_file(d / "m.jsonl", log_with_epoch_lines(true));
  plot_learning_curves(d / "m.jsonl", d / "m.png", o);
  cv::Mat img = cv::imread(d / "m.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  // plot area x = 90 .. 90 + 580 for steps 0 .. 40: step 20 at x = 380, in every panel (3 here)
  EXPECT_GT(marker_pixels(img, 378, 383), 3 * 60) << "no dashed line at step 20";
  EXPECT_GT(marker_pixels(img, 384, 670), 30) << "no label to the right of the line";
  EXPECT_EQ(marker_pixels(img, 0, 370), 0);
  test::write_file(d / "p.jsonl", log_with_epoch_lines(false));
  plot_learning_curves(d / "p.jsonl", d / "p.png", o);
  EXPECT_EQ(marker_pixels(cv::imread(d / "p.png", cv::IMREAD_COLOR), 0, 900), 0);
#endif
}

TEST(PlotCli, WritesThePng) {
  if (!test::fs::exists(test::sw_bin())) GTEST_SKIP() << "the sparseworld program is not built (" << test::sw_bin() << ")";
  if (!plot_available()) GTEST_SKIP() << "built without OpenCV";
  test::TempDir d;
  test::write_file(d / "metrics.jsonl", sample_log());
  auto r = test::run(test::sw_bin() + " plot --log " + (d / "metrics.jsonl") + " --out " + (d / "c.png"));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("4 panels"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("marked at step 20: finetune: forecast terms added"), std::string::npos) << r.output;
  EXPECT_GT(test::fs::file_size(d / "c.png"), 5000u);
  r = test::run(test::sw_bin() + " plot --log " + (d / "nope.jsonl") + " --out " + (d / "c.png"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("nope.jsonl"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace sw
