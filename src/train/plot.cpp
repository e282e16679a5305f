#include "train/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>

#include "core/error.h"
#include "data/json.h"

#ifdef SW_HAVE_OPENCV
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#endif

namespace sw {

std::map<std::string, Curve> read_log_curves(const std::string& path, const std::string& kind) {
  std::ifstream in(path);
  if (!in) SW_THROW(DataError, "cannot open training log '", path, "'");
  std::map<std::string, Curve> out;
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
    for (const auto& [key, val] : v.members) {
      if (key == "step" || key == "epoch" || val.type != json::Type::Number || !std::isfinite(val.number)) continue;
      Curve& c = out[std::string(key)];
      c.x.push_back(step->number);
      c.y.push_back(val.number);
    }
  }
  return out;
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

void draw_panel(cv::Mat& img, const cv::Rect& area, const std::string& title, const std::vector<Line>& lines, bool log_y,
                double x0, double x1, const std::string& x_label) {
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
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::vector<std::string> plot_learning_curves(const std::string& jsonl_path, const std::string& png_path,
                                              const PlotOptions& o) {
  const auto train = read_log_curves(jsonl_path, "train");
  const auto eval = read_log_curves(jsonl_path, "eval");
  SW_CHECK_DATA(!train.empty(), "training log '", jsonl_path, "' has no \"kind\":\"train\" lines");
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
      Curve pct = c;
      for (auto& y : pct.y) y *= 100;
      p.lines.push_back({k.substr(k.find('/') + 1) + " %", pct, kColors[ci++ % 10], 2, true});
      if (p.lines.size() >= 10) break;
    }
    if (!p.lines.empty()) panels.push_back(std::move(p));
  }

  const int h = o.panel_height * static_cast<int>(panels.size());
  cv::Mat img(h, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  std::vector<std::string> titles;
  for (size_t i = 0; i < panels.size(); ++i) {
    draw_panel(img, cv::Rect(0, static_cast<int>(i) * o.panel_height, o.width, o.panel_height), panels[i].title,
               panels[i].lines, panels[i].log_y, x0, x1, "optimiser step");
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
