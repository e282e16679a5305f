// Learning curves from a training log (<work_dir>/metrics.jsonl, one JSON object per line as the trainer
// writes them: {"kind":"train"|"eval","step":S,"epoch":E,"<name>":value,...}, and at the start of every epoch
// {"kind":"epoch","step":S,"epoch":E,"phase":"pretrain"|"finetune","forecast_steps":K,...}) drawn to a PNG with
// OpenCV.
// Used by `sparseworld plot`. Without OpenCV (SW_HAVE_OPENCV unset) only the log reading is available.
#pragma once
#include <map>
#include <string>
#include <vector>

namespace sw {

/// One curve: (step, value) points in file order.
struct Curve {
  std::vector<double> x, y;
};

/// All numeric fields of the lines of `kind` ("train" or "eval") keyed by field name (step / epoch
/// excluded), x = the line's "step". Null values and non-numeric fields are skipped. Throws DataError
/// naming the file and line for an unreadable file or a line that is not a JSON object.
std::map<std::string, Curve> read_log_curves(const std::string& jsonl_path, const std::string& kind);

/// A vertical marker of the curves: where training changes phase, at the optimiser steps done before the change.
struct PhaseMark {
  double step = 0;
  std::string label;
  bool major = false;  ///< the start of finetuning (drawn bold); else a step of the forecast curriculum
};

/// Where the log's training changes phase: finetuning starting ("finetune: forecast terms added", major) and each
/// later epoch that adds a forecast step ("K=2", ...), from the "epoch" lines. Logs without them (older trainers):
/// the last logged step before forecast terms (train/loss/fu<k>.*) first turn non-zero, i.e. the epoch boundary,
/// since the trainer logs the last step of every epoch. Throws as read_log_curves.
std::vector<PhaseMark> read_phase_marks(const std::string& jsonl_path);

/// Centred moving average over `window` points (window 1 = the curve itself).
Curve smooth_curve(const Curve& c, int window);

struct PlotOptions {
  int width = 1200;
  int panel_height = 340;
  int smooth = 5;  ///< moving-average window of the loss panels (raw points are drawn faintly)
};

/// Whether this build can draw (OpenCV).
bool plot_available();

/// Draw the learning curves of `jsonl_path` to `png_path`: panel 1 the total training loss (log y),
/// panel 2 the loss groups (at each step the sum of the point terms, of the classification terms and of
/// the trajectory terms present then: forecast terms join with the curriculum; log y), panel 3 the
/// learning rate, and, when the log has "eval" lines, a panel of their mIoU / IoU values per step; every panel
/// marks read_phase_marks' steps with vertical lines (the loss sums rise where finetuning adds terms).
/// Returns the panel titles drawn. Throws sw::Error without OpenCV, DataError when the log has no train
/// lines, sw::Error when the PNG cannot be written.
std::vector<std::string> plot_learning_curves(const std::string& jsonl_path, const std::string& png_path,
                                              const PlotOptions& opts = {});

}  // namespace sw
