#include "viz/bev_figure.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>

#include "core/error.h"
#include "viz/bev.h"
#include "viz/palette.h"

namespace sw::viz {
namespace {

constexpr int kMargin = 10;
const char* kRowNames[2] = {"pred", "GT"};

int line_h(int ts) {
  return Canvas::text_height(ts) + 4;
}

std::vector<Eigen::Vector2d> to_frame(const std::vector<Eigen::Vector2d>& pts, const Eigen::Matrix4d& cur2frame) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& p : pts) {
    const Eigen::Vector4d q = cur2frame * Eigen::Vector4d(p.x(), p.y(), 0, 1);
    out.emplace_back(q.x(), q.y());
  }
  return out;
}

}  // namespace

std::string horizon_title(int k) {
  if (k == 0) return "now";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "+%.1f s", 0.5 * k);
  return buf;
}

int legend_height(int ts, bool overlays) {
  return (occ::kNumLabels - 1 + (overlays ? 3 : 0)) * line_h(ts);
}
int legend_width(int ts) {
  return 3 * Canvas::text_height(ts) + Canvas::text_width("construction_vehicle", ts);
}

int draw_legend(Canvas& c, int x, int y, int ts, bool overlays) {
  const int sw = Canvas::text_height(ts), lh = line_h(ts);
  int row = 0;
  for (int l = 0; l < occ::kNumLabels - 1; ++l, ++row) {
    c.fill_rect(x, y + row * lh, 2 * sw, sw - 1, occ_colour(l));
    c.rect_outline(x, y + row * lh, 2 * sw, sw - 1, kPanelBorder, 1);
    c.text(x + 2 * sw + 6, y + row * lh, occ_label_name(l), kTextColour, ts);
  }
  if (!overlays) return row * lh;
  const int yp = y + row * lh + sw / 2;
  c.line(x, yp, x + 2 * sw, yp, kPredTrajColour, std::max(2, ts + 1));
  c.text(x + 2 * sw + 6, y + row++ * lh, "planned", kTextColour, ts);
  const int yg = y + row * lh + sw / 2;
  c.line(x, yg, x + 2 * sw, yg, kGtTrajColour, std::max(2, ts + 1));
  c.text(x + 2 * sw + 6, y + row++ * lh, "GT ego path", kTextColour, ts);
  c.fill_rect(x + sw / 2, y + row * lh, sw, sw - 1, kEgoColour);
  c.rect_outline(x + sw / 2, y + row * lh, sw, sw - 1, kEgoOutline, 1);
  c.text(x + 2 * sw + 6, y + row++ * lh, "ego", kTextColour, ts);
  return row * lh;
}

BevFigureLayout bev_figure_layout(int columns, int scale) {
  BevFigureLayout L;
  L.scale = scale;
  L.text_scale = scale >= 2 ? 2 : 1;
  L.columns = columns;
  L.panel = occ::kGridX * scale;
  const int ts = L.text_scale;
  L.left = kMargin + Canvas::text_width("pred", ts) + 8;
  L.top = kMargin + 2 * line_h(ts) + 4;  // title line, then the horizon labels
  L.legend_x = L.panel_x(columns) + 10;
  L.width = L.legend_x + legend_width(ts) + kMargin;
  const int panels_bottom = L.panel_y(2) + 24 + line_h(ts);  // two rows, then the scale bar
  L.height = std::max(panels_bottom, L.top + legend_height(ts)) + kMargin;
  return L;
}

Canvas render_bev_figure(const BevFigureInput& in, int scale) {
  const int K = static_cast<int>(in.horizon_labels.size());
  SW_CHECK(
      K > 0 && in.pred_bev.size() == size_t(K) && in.gt_bev.size() == size_t(K) && in.cur2frame.size() == size_t(K),
      "render_bev_figure: ", K, " horizon labels but ", in.pred_bev.size(), " prediction, ", in.gt_bev.size(),
      " GT and ", in.cur2frame.size(), " pose columns");
  const BevFigureLayout L = bev_figure_layout(K, scale);
  const int ts = L.text_scale;
  Canvas fig(L.width, L.height, kBackground);
  fig.text(kMargin, kMargin, in.title, kTextColour, ts);
  for (int r = 0; r < 2; ++r)
    fig.text(kMargin, L.panel_y(r) + L.panel / 2 - Canvas::text_height(ts) / 2, kRowNames[r], kTextColour, ts);
  for (int c = 0; c < K; ++c) {
    const std::string& lab = in.horizon_labels[c];
    fig.text(L.panel_x(c) + (L.panel - Canvas::text_width(lab, ts)) / 2, L.top - line_h(ts), lab, kTextColour, ts);
    for (int r = 0; r < 2; ++r) {
      const auto& bev = r == 0 ? in.pred_bev[c] : in.gt_bev[c];
      Canvas panel;
      if (bev.empty()) {
        panel = Canvas(L.panel, L.panel, kMissingPanel);
        const std::string msg = r == 0 ? "no prediction" : "no GT frame";
        panel.text((L.panel - Canvas::text_width(msg, ts)) / 2, L.panel / 2 - Canvas::text_height(ts), msg, kTextColour,
                   ts);
      } else {
        panel = render_bev(bev, scale);
      }
      draw_ego(panel, scale, in.lidar_x);
      if (!in.gt_traj.empty()) draw_trajectory(panel, to_frame(in.gt_traj, in.cur2frame[c]), kGtTrajColour, scale);
      if (!in.pred_traj.empty())
        draw_trajectory(panel, to_frame(in.pred_traj, in.cur2frame[c]), kPredTrajColour, scale);
      fig.blit(panel, L.panel_x(c), L.panel_y(r));
      fig.rect_outline(L.panel_x(c) - 1, L.panel_y(r) - 1, L.panel + 2, L.panel + 2, kPanelBorder, 1);
    }
  }
  draw_scale_bar(fig, L.panel_x(0), L.panel_y(2) + 12, 10.0, scale, ts);
  const std::string note = "x forward = up, y left = left; 80 m x 80 m per panel, each in its own ego frame";
  fig.text(L.panel_x(1), L.panel_y(2) + 12 - Canvas::text_height(ts) / 2, note, kTextColour, ts);
  draw_legend(fig, L.legend_x, L.top, ts);
  return fig;
}

}  // namespace sw::viz
