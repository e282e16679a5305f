#include "train/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <regex>

#include "core/error.h"
#include "io/json.h"
#include "train/evaluator.h"

#ifdef SW_HAVE_OPENCV
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#endif

namespace sw {

namespace {

/// Call fn(line object, its "step", "file:line") for every line of `kind` of the log.
template <class F>
void for_each_log_line(const std::string& path, const std::string& kind, F&& fn) {
  std::ifstream in(path);
  if (!in) SW_THROW(DataError, "cannot open training log '", path, "'");
  std::string line;
  int64_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string name = path + ":" + std::to_string(line_no);
    json::Document doc = json::Document::from_string(line, name);
    const json::Value& v = doc.root();
    if (v.type != json::Type::Object) SW_THROW(DataError, name, ": expected a JSON object, got ", json::type_name(v.type));
    const json::Value* k = v.find("kind");
    if (!k || k->type != json::Type::String || k->str != kind) continue;
    const json::Value* step = v.find("step");
    if (!step || step->type != json::Type::Number) SW_THROW(DataError, name, ": no numeric \"step\"");
    fn(v, step->number, name);
  }
}

}  // namespace

std::map<std::string, Curve> read_log_curves(const std::string& path, const std::string& kind) {
  std::map<std::string, Curve> out;
  for_each_log_line(path, kind, [&](const json::Value& v, double step, const std::string&) {
    for (const auto& [key, val] : v.members) {
      if (key == "step" || key == "epoch" || val.type != json::Type::Number || !std::isfinite(val.number)) continue;
      Curve& c = out[std::string(key)];
      c.x.push_back(step);
      c.y.push_back(val.number);
    }
  });
  return out;
}

std::vector<PhaseMark> read_phase_marks(const std::string& path) {
  static const std::string kFinetune = "finetune: forecast terms added";
  struct EpochLine {
    double step;
    std::string phase;
    double forecast_steps;
  };
  std::vector<EpochLine> epochs;
  for_each_log_line(path, "epoch", [&](const json::Value& v, double step, const std::string&) {
    const json::Value* phase = v.find("phase");
    const json::Value* k = v.find("forecast_steps");
    if (!phase || phase->type != json::Type::String) return;
    epochs.push_back({step, std::string(phase->str), k && k->type == json::Type::Number ? k->number : 0.0});
  });
  std::vector<PhaseMark> marks;
  if (!epochs.empty()) {
    for (size_t i = 1; i < epochs.size(); ++i) {
      const EpochLine &a = epochs[i - 1], &b = epochs[i];
      if (a.phase == "pretrain" && b.phase == "finetune")
        marks.push_back({b.step, kFinetune, true});
      else if (a.phase == "finetune" && b.phase == "finetune" && b.forecast_steps > a.forecast_steps)
        marks.push_back({b.step, "K=" + std::to_string(static_cast<int64_t>(b.forecast_steps)), false});
    }
    return marks;
  }
  // older logs: forecast term k of the curriculum is logged with weight 0 before its phase, so its first non-zero
  // value follows the boundary; the trainer logs every epoch's last step, the boundary itself
  const auto train = read_log_curves(path, "train");
  std::vector<double> logged;
  for (const auto& [key, c] : train) logged.insert(logged.end(), c.x.begin(), c.x.end());
  std::sort(logged.begin(), logged.end());
  std::map<int64_t, double> first_nonzero;  // forecast step k -> first step with a non-zero term
  static const std::regex re("train/loss/fu([0-9]+)\\..*");
  for (const auto& [key, c] : train) {
    std::smatch m;
    if (!std::regex_match(key, m, re)) continue;
    const int64_t k = std::stoll(m[1]);
    for (size_t i = 0; i < c.x.size(); ++i)
      if (c.y[i] != 0) {
        auto it = first_nonzero.find(k);
        if (it == first_nonzero.end() || c.x[i] < it->second) first_nonzero[k] = c.x[i];
        break;
      }
  }
  for (const auto& [k, first] : first_nonzero) {
    auto it = std::lower_bound(logged.begin(), logged.end(), first);
    if (it == logged.begin()) continue;  // forecasts from the first logged step on: no change to mark
    const double boundary = *std::prev(it);
    if (!marks.empty() && boundary <= marks.back().step) continue;
    marks.push_back({boundary, k == 1 ? kFinetune : "K=" + std::to_string(k), k == 1});
  }
  return marks;
}

Curve smooth_curve(const Curve& c, int window) {
  if (window <= 1 || c.y.size() < 2) return c;
  Curve s;
  s.x = c.x;
  const int64_t n = static_cast<int64_t>(c.y.size()), h = window / 2;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t lo = std::max<int64_t>(0, i - h), hi = std::min<int64_t>(n - 1, i + h);
    double sum = 0;
    for (int64_t j = lo; j <= hi; ++j) sum += c.y[j];
    s.y.push_back(sum / static_cast<double>(hi - lo + 1));
  }
  return s;
}

#ifdef SW_HAVE_OPENCV
bool plot_available() { return true; }

namespace {

struct Line {
  std::string label;
  Curve curve;
  cv::Scalar color;
  int thickness = 2;
  bool in_legend = true;
};

const cv::Scalar kColors[] = {{180, 119, 31}, {14, 127, 255}, {44, 160, 44}, {40, 39, 214}, {189, 103, 148},
                              {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23}};

cv::Scalar faint(const cv::Scalar& c) { return {(c[0] + 2 * 255) / 3, (c[1] + 2 * 255) / 3, (c[2] + 2 * 255) / 3}; }

std::string tick_text(double v) {
  char buf[32];
  const double a = std::abs(v);
  if (a != 0 && (a < 1e-2 || a >= 1e5)) std::snprintf(buf, sizeof(buf), "%.1e", v);
  else if (a < 1) std::snprintf(buf, sizeof(buf), "%.3g", v);
  else std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}

// the start of finetuning; the curriculum's further steps in grey
const cv::Scalar kPhaseColor{90, 30, 150};
const cv::Scalar kCurriculumColor{150, 150, 150};

void draw_panel(cv::Mat& img, const cv::Rect& area, const std::string& title, const std::vector<Line>& lines, bool log_y,
                double x0, double x1, const std::string& x_label, const std::vector<PhaseMark>& marks) {
  const int left = 90, right = 230, top = 34, bottom = 44;
  const cv::Rect plot(area.x + left, area.y + top, area.width - left - right, area.height - top - bottom);
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  cv::putText(img, title, {area.x + left, area.y + 22}, font, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  double y0 = std::numeric_limits<double>::infinity(), y1 = -y0;
  auto ty = [&](double y) { return log_y ? std::log10(y) : y; };
  for (const auto& l : lines)
    for (double y : l.curve.y)
      if (!log_y || y > 0) {
        y0 = std::min(y0, ty(y));
        y1 = std::max(y1, ty(y));
      }
  if (!std::isfinite(y0)) {
    y0 = 0;
    y1 = 1;
  }
  if (y1 - y0 < 1e-9) {
    y0 -= 0.5;
    y1 += 0.5;
  }
  const double pad = 0.05 * (y1 - y0);
  // a linear axis of non-negative values (the learning rate, IoUs) does not pad below zero
  y0 = !log_y && y0 >= 0 ? std::max(0.0, y0 - pad) : y0 - pad;
  y1 += pad;
  if (x1 - x0 < 1e-9) x1 = x0 + 1;
  auto px = [&](double x) { return plot.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * plot.width)); };
  auto py = [&](double y) {
    return plot.y + plot.height - static_cast<int>(std::lround((ty(y) - y0) / (y1 - y0) * plot.height));
  };
  // grid and ticks
  const int nt = 5;
  for (int i = 0; i <= nt; ++i) {
    const double v = y0 + (y1 - y0) * i / nt;
    const int yy = plot.y + plot.height - static_cast<int>(std::lround(static_cast<double>(i) / nt * plot.height));
    cv::line(img, {plot.x, yy}, {plot.x + plot.width, yy}, {225, 225, 225}, 1);
    cv::putText(img, tick_text(log_y ? std::pow(10.0, v) : v), {area.x + 8, yy + 5}, font, 0.45, {60, 60, 60}, 1,
                cv::LINE_AA);
    const double xv = x0 + (x1 - x0) * i / nt;
    const int xx = plot.x + static_cast<int>(std::lround(static_cast<double>(i) / nt * plot.width));
    cv::line(img, {xx, plot.y}, {xx, plot.y + plot.height}, {235, 235, 235}, 1);
    cv::putText(img, tick_text(xv), {xx - 14, plot.y + plot.height + 18}, font, 0.45, {60, 60, 60}, 1, cv::LINE_AA);
  }
  cv::rectangle(img, plot, {0, 0, 0}, 1);
  cv::putText(img, x_label, {plot.x + plot.width / 2 - 20, plot.y + plot.height + 38}, font, 0.5, {0, 0, 0}, 1,
              cv::LINE_AA);
  if (log_y)
    cv::putText(img, "(log scale)", {area.x + left + 8 + static_cast<int>(title.size()) * 11, area.y + 22}, font, 0.45,
                {90, 90, 90}, 1, cv::LINE_AA);
  // phase changes: dashed vertical lines under the curves, labels over them
  auto visible = [&](const PhaseMark& m) { return m.step >= x0 && m.step <= x1; };
  for (const auto& m : marks) {
    if (!visible(m)) continue;
    const int xx = px(m.step);
    for (int y = plot.y; y < plot.y + plot.height; y += 9)
      cv::line(img, {xx, y}, {xx, std::min(y + 5, plot.y + plot.height)}, m.major ? kPhaseColor : kCurriculumColor,
               m.major ? 2 : 1);
  }
  // curves
  int legend_row = 0;
  for (const auto& l : lines) {
    std::vector<cv::Point> pts;
    for (size_t i = 0; i < l.curve.x.size(); ++i)
      if (!log_y || l.curve.y[i] > 0) pts.emplace_back(px(l.curve.x[i]), py(l.curve.y[i]));
    if (pts.size() == 1) cv::circle(img, pts[0], 3, l.color, cv::FILLED, cv::LINE_AA);
    if (pts.size() > 1) cv::polylines(img, pts, false, l.color, l.thickness, cv::LINE_AA);
    if (pts.size() <= 20)  // few points (evaluations): mark them
      for (const auto& p : pts) cv::circle(img, p, 4, l.color, cv::FILLED, cv::LINE_AA);
    if (!l.in_legend) continue;
    const int ly = plot.y + 14 + 22 * legend_row++;
    cv::line(img, {plot.x + plot.width + 12, ly - 4}, {plot.x + plot.width + 36, ly - 4}, l.color, 3, cv::LINE_AA);
    cv::putText(img, l.label, {plot.x + plot.width + 42, ly}, font, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (const auto& m : marks) {
    if (!visible(m)) continue;
    const double scale = m.major ? 0.45 : 0.38;
    int base = 0;
    const cv::Size ts = cv::getTextSize(m.label, font, scale, 1, &base);
    const int xx = px(m.step);
    // right of the line, or left of it near the right edge; the curriculum's labels along the bottom
    const int tx = xx + 5 + ts.width <= plot.x + plot.width ? xx + 5 : xx - 5 - ts.width;
    const int ty = m.major ? plot.y + 16 : plot.y + plot.height - 6;
    cv::putText(img, m.label, {tx, ty}, font, scale, m.major ? kPhaseColor : cv::Scalar(110, 110, 110), 1, cv::LINE_AA);
  }
}

/// The "eval" curves in the units of metrics.json (scores in percent, L2 in metres). A line with a "units"
/// object is in them already; an older line without one holds the scores and shares as fractions, scaled here
/// line by line, so a log that a resumed run continued after the change plots as one curve.
std::map<std::string, Curve> read_eval_curves_in_report_units(const std::string& path) {
  std::map<std::string, Curve> out;
  for_each_log_line(path, "eval", [&](const json::Value& v, double step, const std::string&) {
    const bool fractions = v.find("units") == nullptr;
    for (const auto& [key, val] : v.members) {
      if (key == "step" || key == "epoch" || val.type != json::Type::Number || !std::isfinite(val.number)) continue;
      const std::string name(key);
      double y = val.number;
      if (fractions && name.rfind("eval/", 0) == 0) y = eval_metric_in_report_units(name.substr(5), y);
      Curve& c = out[name];
      c.x.push_back(step);
      c.y.push_back(y);
    }
  });
  return out;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::vector<std::string> plot_learning_curves(const std::string& jsonl_path, const std::string& png_path,
                                              const PlotOptions& o) {
  const auto train = read_log_curves(jsonl_path, "train");
  const auto eval = read_eval_curves_in_report_units(jsonl_path);
  SW_CHECK_DATA(!train.empty(), "training log '", jsonl_path, "' has no \"kind\":\"train\" lines");
  const auto marks = read_phase_marks(jsonl_path);
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0;
  for (const auto* m : {&train, &eval})
    for (const auto& [k, c] : *m)
      for (double x : c.x) {
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
      }
  x0 = std::min(x0, 0.0);

  struct Panel {
    std::string title;
    std::vector<Line> lines;
    bool log_y;
  };
  std::vector<Panel> panels;
  auto with_raw = [&](std::vector<Line>& lines, const std::string& label, const Curve& c, const cv::Scalar& color) {
    lines.push_back({label + " (raw)", c, faint(color), 1, false});
    lines.push_back({label, smooth_curve(c, o.smooth), color, 2, true});
  };
  {
    Panel p{"training loss (total)", {}, true};
    auto it = train.find("train/loss/total");
    SW_CHECK_DATA(it != train.end(), "training log '", jsonl_path, "' has no train/loss/total values");
    with_raw(p.lines, "total", it->second, kColors[0]);
    panels.push_back(std::move(p));
  }
  {
    std::vector<const Curve*> pts, cls, traj;
    for (const auto& [k, c] : train) {
      if (k.rfind("train/loss/", 0) != 0 || k == "train/loss/total") continue;
      if (ends_with(k, ".loss_pts")) pts.push_back(&c);
      else if (ends_with(k, ".loss_cls")) cls.push_back(&c);
      else if (k.find("loss_traj") != std::string::npos) traj.push_back(&c);
    }
    Panel p{"loss groups (sum of the terms)", {}, true};
    int ci = 1;
    for (const auto& [label, group] : std::vector<std::pair<std::string, std::vector<const Curve*>>>{
             {"points (Chamfer)", pts}, {"classification", cls}, {"trajectory", traj}}) {
      if (group.empty()) continue;
      // terms appear over time (forecast steps of the curriculum): sum the terms present at each step
      Curve s;
      std::map<double, double> acc;
      for (const Curve* c : group)
        for (size_t i = 0; i < c->x.size(); ++i) acc[c->x[i]] += c->y[i];
      for (const auto& [x, y] : acc) {
        s.x.push_back(x);
        s.y.push_back(y);
      }
      with_raw(p.lines, label, s, kColors[ci++]);
    }
    if (!p.lines.empty()) panels.push_back(std::move(p));
  }
  if (auto it = train.find("train/lr"); it != train.end())
    panels.push_back({"learning rate", {{"lr", it->second, kColors[4], 2, true}}, false});
  {
    Panel p{"evaluation on the held-out split", {}, false};
    int ci = 0;
    for (const auto& [k, c] : eval) {
      const bool score = k.find("miou/") != std::string::npos || k.find("iou/") != std::string::npos;
      if (!score || k.find("baseline") != std::string::npos) continue;
      p.lines.push_back({k.substr(k.find('/') + 1) + " %", c, kColors[ci++ % 10], 2, true});
      if (p.lines.size() >= 10) break;
    }
    if (!p.lines.empty()) panels.push_back(std::move(p));
  }

  const int h = o.panel_height * static_cast<int>(panels.size());
  cv::Mat img(h, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  std::vector<std::string> titles;
  for (size_t i = 0; i < panels.size(); ++i) {
    draw_panel(img, cv::Rect(0, static_cast<int>(i) * o.panel_height, o.width, o.panel_height), panels[i].title,
               panels[i].lines, panels[i].log_y, x0, x1, "optimiser step", marks);
    titles.push_back(panels[i].title);
  }
  bool ok = false;
  try {
    ok = cv::imwrite(png_path, img);
  } catch (const cv::Exception& e) {
    SW_THROW(Error, "cannot write '", png_path, "': ", e.what());
  }
  SW_CHECK(ok, "cannot write '", png_path, "'");
  return titles;
}

#else
bool plot_available() { return false; }

std::vector<std::string> plot_learning_curves(const std::string&, const std::string&, const PlotOptions&) {
  SW_THROW(Error, "sparseworld plot needs OpenCV, which this build does not have (configure with SW_USE_OPENCV=ON "
           "and OpenCV installed)");
}
#endif

}  // namespace sw
