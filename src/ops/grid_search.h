// The uniform grid of the exact grid 1-NN search, shared by the CPU search (losses/nearest_neighbor.cpp,
// nearest_neighbor_grid) and the CUDA one (ops/nearest_neighbor_kernel.cu): the grid's shape from the reference
// set's bounding box, the cell of a coordinate, and the walk over shells of cells with its stopping bound. Plain
// C++ without LibTorch, host and device (nvcc) alike, so that both searches visit the same cells in the same
// order and stop at the same shell.
#pragma once
#include <cmath>
#include <cstdint>

#if defined(__CUDACC__)
#define SW_HOST_DEVICE __host__ __device__
#else
#define SW_HOST_DEVICE
#endif

namespace sw::ops::grid {

struct GridShape {
  double lo[3] = {0, 0, 0};
  double cell = 1;
  int64_t dims[3] = {1, 1, 1};
};

/// The grid of a reference set of m points with bounding box [lo, hi]: the cell edge is the mean spacing over the
/// extents that are not degenerate (a flat set is bucketed in 2-D), grown by 1.25 until the cells fit max_cells.
SW_HOST_DEVICE inline GridShape shape_from_box(const double lo[3], const double hi[3], int64_t m, int64_t max_cells) {
  GridShape g;
  double ext[3], max_ext = 0;
  for (int a = 0; a < 3; ++a) {
    g.lo[a] = lo[a];
    ext[a] = hi[a] - lo[a];
    if (ext[a] > max_ext) max_ext = ext[a];
  }
  double vol = 1;
  int k = 0;
  for (int a = 0; a < 3; ++a)
    if (ext[a] > 1e-3 * max_ext && ext[a] > 0) vol *= ext[a], ++k;
  g.cell = k == 0 ? 1.0 : ::pow(vol / static_cast<double>(m), 1.0 / k);
  for (;;) {
    int64_t cells = 1;
    for (int a = 0; a < 3; ++a) cells *= g.dims[a] = static_cast<int64_t>(::floor(ext[a] / g.cell)) + 1;
    if (cells <= max_cells) break;
    g.cell *= 1.25;
  }
  return g;
}

/// Cell coordinate of v on axis a (not clamped: a query may lie outside the grid).
SW_HOST_DEVICE inline int64_t cell_of(const GridShape& g, double v, int a) {
  return static_cast<int64_t>(::floor((v - g.lo[a]) / g.cell));
}

/// Linear id of an in-grid cell (x fastest).
SW_HOST_DEVICE inline int64_t cell_id(const GridShape& g, int64_t x, int64_t y, int64_t z) {
  return (z * g.dims[1] + y) * g.dims[0] + x;
}

/// Linear id of the cell of a reference point (clamped into the grid against rounding at the box's faces).
SW_HOST_DEVICE inline int64_t ref_cell_id(const GridShape& g, float x, float y, float z) {
  const float p[3] = {x, y, z};
  int64_t c[3];
  for (int a = 0; a < 3; ++a) {
    const int64_t v = cell_of(g, p[a], a);
    c[a] = v < 0 ? 0 : (v > g.dims[a] - 1 ? g.dims[a] - 1 : v);
  }
  return cell_id(g, c[0], c[1], c[2]);
}

/// Calls scan(linear cell id) for the in-grid cells of shells at growing Chebyshev distance r from the query's cell
/// c, until no unvisited cell can hold a point as near as `best` (which scan lowers): a cell at distance >= r + 1
/// is at least r cell edges away, and a computed squared distance is within a few ulp of the true one, so
/// stopping when best < (r edge)^2 (1 - 1e-5) never drops a nearer or equally near point.
template <class Scan>
SW_HOST_DEVICE inline void scan_shells(const GridShape& g, const int64_t c[3], const float& best, Scan& scan) {
  int64_t r0 = 0, rmax = 0;  // shells below r0 hold no cell; shell rmax reaches every cell
  for (int a = 0; a < 3; ++a) {
    const int64_t below = c[a] < 0 ? -c[a] : (c[a] >= g.dims[a] ? c[a] - g.dims[a] + 1 : 0);
    const int64_t reach = c[a] > g.dims[a] - 1 - c[a] ? c[a] : g.dims[a] - 1 - c[a];
    if (below > r0) r0 = below;
    if (reach > rmax) rmax = reach;
  }
  for (int64_t r = r0; r <= rmax; ++r) {
    int64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = c[a] - r < 0 ? 0 : c[a] - r;
      hi[a] = c[a] + r > g.dims[a] - 1 ? g.dims[a] - 1 : c[a] + r;
    }
    for (int64_t z = lo[2]; z <= hi[2]; ++z)
      for (int64_t y = lo[1]; y <= hi[1]; ++y) {
        if (z - c[2] == r || c[2] - z == r || y - c[1] == r || c[1] - y == r) {
          for (int64_t x = lo[0]; x <= hi[0]; ++x) scan(cell_id(g, x, y, z));
        } else {  // inside the shell's z and y faces: only its two x faces
          if (c[0] - r >= 0 && c[0] - r < g.dims[0]) scan(cell_id(g, c[0] - r, y, z));
          if (r > 0 && c[0] + r >= 0 && c[0] + r < g.dims[0]) scan(cell_id(g, c[0] + r, y, z));
        }
      }
    const double bound = static_cast<double>(r) * g.cell;
    if (static_cast<double>(best) < bound * bound * (1.0 - 1e-5)) break;
  }
}

}  // namespace sw::ops::grid
