#include "viz/visualize.h"

#include <spdlog/spdlog.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>

#include "core/error.h"
#include "data/image.h"
#include "io/npz.h"
#include "data/nuscenes_tables.h"
#include "data/temporal.h"
#include "eval/occ_dir_eval.h"
#include "eval/plan_eval.h"
#include "viz/bev.h"
#include "viz/bev_figure.h"
#include "viz/camera_overlay.h"
#include "viz/gif.h"
#include "viz/png.h"

namespace sw::viz {
namespace fs = std::filesystem;

namespace {

constexpr int kMaxHorizon = 6;

std::vector<uint8_t> read_grid(const std::string& path) {
  const torch::Tensor t = read_prediction_npz(path).contiguous();
  return std::vector<uint8_t>(t.data_ptr<uint8_t>(), t.data_ptr<uint8_t>() + t.numel());
}

/// The ego path of a sample in the current ego frame (x forward, y left): the current LiDAR origin, then the
/// waypoints, given in the LiDAR frame (x right, y forward; `lidar` = true) or already in the ego frame.
std::vector<Eigen::Vector2d> ego_path(const std::vector<Eigen::Vector2d>& wps, const Eigen::Matrix4d& lidar2ego,
                                      bool lidar) {
  std::vector<Eigen::Vector2d> out;
  out.emplace_back(lidar2ego(0, 3), lidar2ego(1, 3));
  for (const auto& w : wps) {
    if (!lidar) {
      out.push_back(w);
      continue;
    }
    const Eigen::Vector4d q = lidar2ego * Eigen::Vector4d(w.x(), w.y(), 0, 1);
    out.emplace_back(q.x(), q.y());
  }
  return out;
}

Canvas image_to_canvas(const ImageU8& bgr) {
  Canvas c(bgr.width, bgr.height);
  auto& px = c.rgb();
  for (size_t i = 0, n = size_t(bgr.width) * bgr.height; i < n; ++i) {
    px[3 * i] = bgr.data[3 * i + 2];
    px[3 * i + 1] = bgr.data[3 * i + 1];
    px[3 * i + 2] = bgr.data[3 * i];
  }
  return c;
}

}  // namespace

PlanFile read_planned_trajectories(const std::string& path) {
  PlanFile f = read_plan_file(path);
  if (f.frame == PlanFrame::kUnknown) {
    spdlog::debug("visualize: '{}' does not name its frame (no header); reading it as ego frame, what eval and infer "
                  "wrote before the header", path);
    f.frame = PlanFrame::kEgo;
  } else {
    spdlog::debug("visualize: '{}' holds {}-frame waypoints", path, plan_frame_name(f.frame));
  }
  return f;
}

std::vector<Eigen::Vector2d> planned_waypoints_ego(const torch::Tensor& wp, PlanFrame frame,
                                                   const Eigen::Matrix4d& lidar2ego) {
  SW_CHECK(frame == PlanFrame::kEgo || frame == PlanFrame::kLidar, "planned_waypoints_ego: the frame is unknown");
  SW_CHECK(wp.dim() == 2 && wp.size(1) == 2, "planned_waypoints_ego: expected (S, 2) waypoints, got ", wp.sizes());
  const torch::Tensor ego = (frame == PlanFrame::kLidar ? plan_lidar_to_ego(wp, lidar2ego) : wp)
                                .to(torch::kCPU, torch::kFloat64)
                                .contiguous();
  const auto a = ego.accessor<double, 2>();
  std::vector<Eigen::Vector2d> out;
  for (int64_t s = 0; s < ego.size(0); ++s) out.emplace_back(a[s][0], a[s][1]);
  return out;
}

std::string resolve_version(const std::string& dataroot, const std::string& version) {
  if (!version.empty()) return version;
  SW_CHECK_DATA(fs::is_directory(dataroot), "dataroot '", dataroot, "' is not a folder");
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(dataroot))
    if (e.is_directory() && e.path().filename().string().rfind("v1.0-", 0) == 0)
      found.push_back(e.path().filename().string());
  std::sort(found.begin(), found.end());
  if (found.size() != 1) {
    std::string list;
    for (const auto& f : found) list += (list.empty() ? "" : ", ") + f;
    SW_THROW(ConfigError, "dataroot '", dataroot, "' holds ", found.size(), " table folders (v1.0-*)",
             found.empty() ? std::string() : ": " + list, "; pass --version");
  }
  return found[0];
}

namespace {

/// predictions/<k>/<token>.npz of a prediction folder: per horizon k (0 .. the largest k present), token -> file.
std::vector<std::map<std::string, std::string>> index_predictions(const std::string& pred_dir) {
  const fs::path pred_root = fs::path(pred_dir) / "predictions";
  SW_CHECK_DATA(fs::is_directory(pred_root / "0"), "prediction folder '", pred_dir,
                "' has no predictions/0/ (expected <pred>/predictions/<k>/<sample_token>.npz, k = 0 current, "
                "1..6 forecast horizons)");
  int max_k = 0;
  for (int k = 1; k <= kMaxHorizon; ++k)
    if (fs::is_directory(pred_root / std::to_string(k))) max_k = k;
  std::vector<std::map<std::string, std::string>> pred_index(max_k + 1);
  for (int k = 0; k <= max_k; ++k)
    if (fs::is_directory(pred_root / std::to_string(k)))
      for (const auto& e : fs::directory_iterator(pred_root / std::to_string(k)))
        if (e.is_regular_file() && e.path().extension() == ".npz")
          pred_index[k][e.path().stem().string()] = e.path().string();
  SW_CHECK_DATA(!pred_index[0].empty(), "no <token>.npz in '", (pred_root / "0").string(), "'");
  return pred_index;
}

/// The BEV figure's input of one sample: predicted and GT grids per horizon, the GT and planned trajectories.
/// `pred_now` receives the current-frame prediction (empty when absent).
BevFigureInput bev_input(const TemporalSample& ts, const std::vector<std::map<std::string, std::string>>& pred_index,
                         const std::map<std::string, std::string>& gt_index, const PlanFile& plans,
                         std::vector<uint8_t>& pred_now) {
  const int max_k = int(pred_index.size()) - 1;
  BevFigureInput in;
  in.title = ts.scene + "  frame " + std::to_string(ts.frame_idx) + "  sample " + ts.token +
             "   top: prediction, bottom: Occ3D GT";
  for (int k = 0; k <= max_k; ++k) in.horizon_labels.push_back(horizon_title(k));
  in.lidar_x = ts.lidar2ego(0, 3);
  for (int k = 0; k <= max_k; ++k) {
    auto it = pred_index[k].find(ts.token);
    std::vector<uint8_t> grid = it == pred_index[k].end() ? std::vector<uint8_t>{} : read_grid(it->second);
    if (k == 0) pred_now = grid;
    in.pred_bev.push_back(grid.empty() ? grid : bev_labels(grid));
    const bool real = k == 0 || ts.traj_mask[k - 1] > 0;
    const std::string tok = k == 0 ? ts.token : ts.future_tokens[k - 1];
    auto gt = real ? gt_index.find(tok) : gt_index.end();
    in.gt_bev.push_back(gt == gt_index.end() ? std::vector<uint8_t>{}
                                             : bev_labels(read_occ3d_labels(gt->second, false).semantics));
    in.cur2frame.push_back(k == 0 ? Eigen::Matrix4d::Identity() : Eigen::Matrix4d(ts.fut2cur[k - 1].inverse()));
  }
  std::vector<Eigen::Vector2d> gt_wp;
  for (size_t k = 0; k < ts.waypoints.size() && ts.traj_mask[k] > 0; ++k) gt_wp.push_back(ts.waypoints[k]);
  if (!gt_wp.empty()) in.gt_traj = ego_path(gt_wp, ts.lidar2ego, /*lidar=*/true);
  if (auto it = plans.waypoints.find(ts.token); it != plans.waypoints.end())
    in.pred_traj = ego_path(planned_waypoints_ego(it->second, plans.frame, ts.lidar2ego), ts.lidar2ego, /*lidar=*/false);
  return in;
}

/// The six cameras of one sample with the current-frame prediction projected onto them, as one PNG.
std::string write_camera_grid(const VisualizeOptions& opt, const TemporalSample& ts, const std::vector<uint8_t>& pred_now,
                              const fs::path& dir) {
  std::vector<Canvas> imgs;
  std::vector<std::string> names;
  for (int c = 0; c < kNumCameras; ++c) {
    const CameraFrame& cf = ts.cameras[size_t(c)];
    const ImageU8 src = read_jpeg((fs::path(opt.dataroot) / cf.filename).string());
    const int w = std::min(opt.camera_width, src.width);
    const int h = std::max(1, int(std::lround(double(src.height) * w / src.width)));
    Canvas im = image_to_canvas(w == src.width && h == src.height ? src : resize_bicubic_pillow(src, w, h));
    if (!pred_now.empty())
      overlay_occupancy(im, scale_projection(cf.ego2img, double(w) / src.width, double(h) / src.height), pred_now);
    imgs.push_back(std::move(im));
    names.push_back(cf.channel);
  }
  const std::string cam_path = (dir / (ts.token + "_cameras.png")).string();
  write_png(cam_path, render_camera_grid(imgs, names,
                                         ts.scene + "  sample " + ts.token + "   predicted occupancy (now) projected, alpha 0.5"));
  return cam_path;
}

}  // namespace

VisualizeResult visualize_predictions(const VisualizeOptions& opt) {
  SW_CHECK(opt.scale >= 1 && opt.scale <= 8, "visualize: scale must be in 1..8, got ", opt.scale);
  SW_CHECK(opt.gif_scale >= 1 && opt.gif_scale <= 8, "visualize: gif scale must be in 1..8, got ", opt.gif_scale);
  SW_CHECK(opt.camera_width >= 16, "visualize: camera width must be >= 16 px, got ", opt.camera_width);
  const auto pred_index = index_predictions(opt.pred_dir);

  PlanFile plans;  // drawn in each sample's ego frame, whatever frame the file names
  const fs::path traj_path = fs::path(opt.pred_dir) / "trajectories.json";
  if (fs::exists(traj_path))
    plans = read_planned_trajectories(traj_path.string());
  else
    spdlog::warn("visualize: no {} — planned trajectories are not drawn", traj_path.string());

  const std::string version = resolve_version(opt.dataroot, opt.version);
  NuScenesLoadOptions lo;
  lo.annotations = false;
  const NuScenesTables tables = NuScenesTables::load(opt.dataroot, version, lo);
  const std::string gt_root = opt.gt_root.empty() ? (fs::path(opt.dataroot) / "gts").string() : opt.gt_root;
  std::map<std::string, std::string> gt_index;
  if (fs::is_directory(gt_root))
    gt_index = index_occ3d_gt(gt_root);
  else
    spdlog::warn("visualize: GT root '{}' does not exist — GT panels stay empty", gt_root);

  // samples in drive order
  std::vector<int32_t> samples;
  for (const auto& [tok, path] : pred_index[0]) samples.push_back(tables.sample_index(tok));
  std::sort(samples.begin(), samples.end(), [&](int32_t a, int32_t b) {
    const auto &sa = tables.samples[a], &sb = tables.samples[b];
    return sa.scene != sb.scene ? sa.scene < sb.scene : sa.frame_idx < sb.frame_idx;
  });
  if (opt.max_samples > 0 && int64_t(samples.size()) > opt.max_samples) samples.resize(size_t(opt.max_samples));

  VisualizeResult res;
  std::map<std::string, std::unique_ptr<GifWriter>> gifs;
  std::vector<std::string> gif_order;
  const auto t0 = std::chrono::steady_clock::now();
  TemporalOptions to;
  to.num_future = kMaxHorizon;
  for (int32_t si : samples) {
    const TemporalSample ts = build_temporal_sample(tables, si, to);
    const fs::path dir = fs::path(opt.out_dir) / ts.scene;
    std::vector<uint8_t> pred_now;
    const BevFigureInput in = bev_input(ts, pred_index, gt_index, plans, pred_now);
    const std::string bev_path = (dir / (ts.token + "_bev.png")).string();
    write_png(bev_path, render_bev_figure(in, opt.scale));
    res.bev_pngs.push_back(bev_path);
    if (opt.gif) {
      const Canvas frame = opt.gif_scale == opt.scale ? read_png(bev_path) : render_bev_figure(in, opt.gif_scale);
      auto& g = gifs[ts.scene];
      if (!g) {
        g = std::make_unique<GifWriter>(frame.width(), frame.height(), opt.gif_delay_cs);
        gif_order.push_back(ts.scene);
      }
      g->add_frame(frame);
    }
    if (opt.cameras) res.camera_pngs.push_back(write_camera_grid(opt, ts, pred_now, dir));
    ++res.samples;
  }
  for (const auto& scene : gif_order) {
    const std::string p = (fs::path(opt.out_dir) / scene / "drive.gif").string();
    gifs[scene]->write(p);
    res.gifs.push_back(p);
  }
  res.seconds_total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res.seconds_per_sample = res.samples ? res.seconds_total / double(res.samples) : 0.0;
  return res;
}

}  // namespace sw::viz
