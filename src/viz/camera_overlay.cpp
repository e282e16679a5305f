#include "viz/camera_overlay.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "viz/bev.h"
#include "viz/bev_figure.h"
#include "viz/palette.h"

namespace sw::viz {

int64_t overlay_occupancy(Canvas& img, const Eigen::Matrix4d& ego2img, const std::vector<uint8_t>& sem,
                          const OverlayOptions& opt) {
  SW_CHECK(sem.size() == size_t(occ::kGridX) * occ::kGridY * occ::kGridZ,
           "overlay_occupancy: expected 200 x 200 x 16 voxels, got ", sem.size());
  struct Splat {
    double depth, u, v, side;
    uint8_t label;
  };
  std::vector<Splat> splats;
  const Eigen::Vector4d up = ego2img * Eigen::Vector4d(0, 0, kVoxel, 0);  // image of a 0.4 m vertical step
  for (int i = 0; i < occ::kGridX; ++i)
    for (int j = 0; j < occ::kGridY; ++j)
      for (int k = 0; k < occ::kGridZ; ++k) {
        const uint8_t l = sem[(size_t(i) * occ::kGridY + j) * occ::kGridZ + k];
        if (l == occ::kFree) continue;
        const Eigen::Vector4d p =
            ego2img * Eigen::Vector4d(kGridMin + kVoxel * (i + 0.5), kGridMin + kVoxel * (j + 0.5),
                                      -1.0 + kVoxel * (k + 0.5), 1.0);
        const double d = p.z();
        if (d < opt.min_depth || d > opt.max_depth) continue;
        const double u = p.x() / d, v = p.y() / d;
        // size: distance between the projections of the centre and the centre 0.4 m higher
        const Eigen::Vector4d q = p + up;
        const double side = std::clamp(std::hypot(q.x() / q.z() - u, q.y() / q.z() - v), 1.0, double(opt.max_side));
        if (u + side < 0 || v + side < 0 || u - side >= img.width() || v - side >= img.height()) continue;
        splats.push_back({d, u, v, side, l});
      }
  std::stable_sort(splats.begin(), splats.end(), [](const Splat& a, const Splat& b) { return a.depth > b.depth; });
  for (const auto& s : splats) {
    const int n = static_cast<int>(std::lround(s.side));
    const int x0 = static_cast<int>(std::floor(s.u - 0.5 * n + 0.5)),
              y0 = static_cast<int>(std::floor(s.v - 0.5 * n + 0.5));
    img.blend_rect(x0, y0, n, n, occ_colour(s.label), opt.alpha);
  }
  return static_cast<int64_t>(splats.size());
}

Eigen::Matrix4d scale_projection(const Eigen::Matrix4d& ego2img, double sx, double sy) {
  Eigen::Matrix4d s = Eigen::Matrix4d::Identity();
  s(0, 0) = sx;
  s(1, 1) = sy;
  return s * ego2img;
}

}  // namespace sw::viz

namespace sw::viz {

Canvas render_camera_grid(const std::vector<Canvas>& images, const std::vector<std::string>& channels,
                          const std::string& title, int ts) {
  SW_CHECK(images.size() == 6 && channels.size() == 6, "render_camera_grid: needs 6 images and channel names, got ",
           images.size(), " and ", channels.size());
  static const int kLayout[2][3] = {{2, 0, 1}, {4, 3, 5}};  // spec indices of the surround layout
  int cw = 0, ch = 0;
  for (const auto& im : images) {
    cw = std::max(cw, im.width());
    ch = std::max(ch, im.height());
  }
  const int margin = 10, gap = 4, top = margin + Canvas::text_height(ts) + 8;
  const int grid_w = 3 * cw + 2 * gap, legend_x = margin + grid_w + 10;
  const int width = legend_x + legend_width(ts) + margin;
  const int height = std::max(top + 2 * ch + gap, top + legend_height(ts, false)) + margin;
  Canvas fig(width, height, kBackground);
  fig.text(margin, margin, title, kTextColour, ts);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) {
      const int idx = kLayout[r][c];
      const int x = margin + c * (cw + gap), y = top + r * (ch + gap);
      fig.blit(images[idx], x, y);
      const std::string& name = channels[idx];
      fig.fill_rect(x, y, Canvas::text_width(name, ts) + 6, Canvas::text_height(ts) + 4, kBackground);
      fig.text(x + 3, y + 2, name, kTextColour, ts);
    }
  draw_legend(fig, legend_x, top, ts, /*overlays=*/false);
  return fig;
}

}  // namespace sw::viz
