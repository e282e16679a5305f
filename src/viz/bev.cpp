#include "viz/bev.h"

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "eval/plan_metrics.h"
#include "viz/palette.h"

namespace sw::viz {

std::vector<uint8_t> bev_labels(const std::vector<uint8_t>& sem) {
  SW_CHECK(sem.size() == size_t(occ::kGridX) * occ::kGridY * occ::kGridZ, "bev_labels: expected ",
           occ::kGridX * occ::kGridY * occ::kGridZ, " voxels (200 x 200 x 16), got ", sem.size());
  std::vector<uint8_t> bev(size_t(occ::kGridX) * occ::kGridY, occ::kFree);
  for (size_t col = 0; col < bev.size(); ++col) {
    const uint8_t* v = &sem[col * occ::kGridZ];
    for (int k = occ::kGridZ - 1; k >= 0; --k)
      if (v[k] != occ::kFree) {
        bev[col] = v[k];
        break;
      }
  }
  return bev;
}

Canvas render_bev(const std::vector<uint8_t>& bev, int scale) {
  SW_CHECK(bev.size() == size_t(occ::kGridX) * occ::kGridY, "render_bev: expected 200 x 200 labels, got ", bev.size());
  SW_CHECK(scale >= 1, "render_bev: scale must be >= 1, got ", scale);
  Canvas c(occ::kGridY * scale, occ::kGridX * scale);
  for (int i = 0; i < occ::kGridX; ++i)
    for (int j = 0; j < occ::kGridY; ++j)
      c.fill_rect((occ::kGridY - 1 - j) * scale, (occ::kGridX - 1 - i) * scale, scale, scale,
                  occ_colour(bev[size_t(i) * occ::kGridY + j]));
  return c;
}

Eigen::Vector2d bev_pixel(double x_forward, double y_left, int scale) {
  const double max = kGridMin + kVoxel * occ::kGridX;  // 40 m
  return {(max - y_left) / kVoxel * scale, (max - x_forward) / kVoxel * scale};
}

void draw_ego(Canvas& panel, int scale, double lidar_x) {
  const double cx = lidar_x + kEgoForwardShift, hl = kEgoLength / 2, hw = kEgoWidth / 2;
  const Eigen::Vector2d a = bev_pixel(cx + hl, hw, scale), b = bev_pixel(cx - hl, -hw, scale);
  const int x0 = static_cast<int>(std::floor(a.x())), y0 = static_cast<int>(std::floor(a.y()));
  const int x1 = static_cast<int>(std::ceil(b.x())), y1 = static_cast<int>(std::ceil(b.y()));
  panel.fill_rect(x0, y0, x1 - x0, y1 - y0, kEgoColour);
  panel.rect_outline(x0, y0, x1 - x0, y1 - y0, kEgoOutline, 1);
}

void draw_trajectory(Canvas& panel, const std::vector<Eigen::Vector2d>& pts, Rgb colour, int scale) {
  const double w = std::max(2.0, 1.0 * scale), dot = std::max(2.5, 1.5 * scale);
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : pts) px.push_back(bev_pixel(p.x(), p.y(), scale));
  for (int pass = 0; pass < 2; ++pass) {  // halo first, then the colour
    const Rgb c = pass == 0 ? kHaloColour : colour;
    const double grow = pass == 0 ? 2.0 : 0.0;
    for (size_t i = 0; i + 1 < px.size(); ++i)
      panel.line(px[i].x(), px[i].y(), px[i + 1].x(), px[i + 1].y(), c, w + grow);
    for (const auto& p : px) panel.disc(p.x(), p.y(), dot + grow / 2, c);
  }
}

void draw_scale_bar(Canvas& c, int x, int y, double metres, int scale, int text_scale) {
  const int len = static_cast<int>(std::lround(metres / kVoxel * scale));
  c.fill_rect(x, y, len, 3, kTextColour);
  c.fill_rect(x, y - 4, 2, 7, kTextColour);
  c.fill_rect(x + len - 2, y - 4, 2, 7, kTextColour);
  std::ostringstream os;
  os << metres << " m";
  c.text(x + len + 6, y - Canvas::text_height(text_scale) / 2 + 1, os.str(), kTextColour, text_scale);
}

}  // namespace sw::viz
