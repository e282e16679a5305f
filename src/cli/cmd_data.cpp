// `sparseworld data check|inspect`: validate a nuScenes + Occ3D dataset folder, or print everything the
// pipeline derives for one sample token as one JSON object (docs/data-eval.md §1.3, §2).
#include <chrono>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "cli/registry.h"
#include "core/error.h"
#include "core/strings.h"
#include "data/dataset.h"
#include "data/index_cache.h"
#include "io/npz.h"
#include "data/occ_gt.h"
#include "data/table_version.h"
#include "data/temporal.h"
#include "io/json.h"
#include "io/json_writer.h"

namespace {

namespace fs = std::filesystem;

std::string q(const std::string& s) { return sw::json::quote(s); }
std::string num(double v) { return std::isfinite(v) ? sw::format_double(v) : "null"; }
template <class M>
std::string mat(const M& m) {
  sw::json::Writer w;
  w.begin_array();
  for (int r = 0; r < m.rows(); ++r) {
    w.begin_array();
    for (int c = 0; c < m.cols(); ++c) w.number(m(r, c));
    w.end_array();
  }
  return w.end_array().str();
}
std::string strs(const std::vector<std::string>& v) {
  sw::json::Writer w;
  w.begin_array();
  for (const auto& x : v) w.value(x);
  return w.end_array().str();
}

/// An object whose values are JSON texts already written (numbers, the arrays above, nested objects): one
/// "key": value per line (str) or all on one line (inline_str).
struct Obj {
  std::vector<std::pair<std::string, std::string>> f;
  Obj& add(const std::string& k, const std::string& raw) {
    f.emplace_back(k, raw);
    return *this;
  }
  std::string str() const { return text(sw::json::Writer::Layout::kBlock); }
  std::string inline_str() const { return text(sw::json::Writer::Layout::kInline); }

 private:
  std::string text(sw::json::Writer::Layout layout) const {
    sw::json::Writer w;
    w.begin_object(layout);
    for (const auto& [k, raw] : f) w.key(k).raw(raw);
    std::string out = w.end_object().str();
    if (!out.empty() && out.back() == '\n') out.pop_back();  // the caller ends the line
    return out;
  }
};

struct DataArgs {
  std::string dataroot, version, occ_root, token;
  int num_frames = 5, num_future = 6, read_gt = 3;
  bool metadata_only = false;
};

void add_tables(CLI::App& app, DataArgs& a) {
  app.add_option("--dataroot", a.dataroot, "nuScenes root holding <version>/*.json and samples/")->required();
  app.add_option("--version", a.version,
                 "table folder under --dataroot (v1.0-trainval, v1.0-mini, v1.0-synth, ...; default: the only "
                 "v1.0-* folder there)");
}

void add_common(CLI::App& app, DataArgs& a) {
  add_tables(app, a);
  app.add_option("--occ-root", a.occ_root,
                 "Occ3D gts/ root (<occ-root>/<scene>/<token>/labels.npz; default: <dataroot>/gts when it exists)");
  app.add_option("--num-frames", a.num_frames, "input key frames T (model.num_frames)")->capture_default_str()
      ->check(CLI::Range(1, 16));
  app.add_option("--num-future", a.num_future, "future key frames F")->capture_default_str()->check(CLI::Range(0, 16));
}

int run_check(const DataArgs& a) {
  auto t0 = std::chrono::steady_clock::now();
  sw::NuScenesTables t = sw::NuScenesTables::load(a.dataroot, a.version);
  double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sw::TemporalOptions opt{a.num_frames, a.num_future};
  auto index = sw::temporal_index(t, {}, opt);
  bool ok = true;
  Obj o;
  o.add("dataroot", q(a.dataroot)).add("version", q(a.version)).add("tables_load_seconds", num(load_s));
  o.add("occ_root", a.occ_root.empty() ? "null" : q(a.occ_root));
  o.add("scenes", std::to_string(t.scenes.size())).add("samples", std::to_string(t.samples.size()));
  o.add("sample_data_records", std::to_string(t.sample_data_records_total));
  o.add("key_frame_sample_data", std::to_string(t.sample_data.size()));
  o.add("ego_pose_records", std::to_string(t.ego_pose_records_total));
  o.add("annotations", std::to_string(t.annotations.size()));
  o.add("temporal_samples", std::to_string(index.size()));
  // every sample must have the 6 cameras and LIDAR_TOP as key frames
  size_t incomplete = 0;
  std::string first_incomplete;
  for (const auto& s : t.samples) {
    for (const char* ch : {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT",
                           "CAM_BACK_RIGHT", "LIDAR_TOP"}) {
      bool found = false;
      for (const auto& d : s.data) found = found || t.sensors[d.first].channel == ch;
      if (!found) {
        if (!incomplete++) first_incomplete = s.token + " lacks " + ch;
        break;
      }
    }
  }
  o.add("samples_missing_a_channel", std::to_string(incomplete));
  if (incomplete) {
    o.add("first_incomplete_sample", q(first_incomplete));
    ok = false;
  }
  if (!a.metadata_only) {
    size_t images = 0, missing = 0;
    std::string first_missing;
    for (const auto& sd : t.sample_data) {
      if (t.channel_of(sd).rfind("CAM_", 0) != 0) continue;
      ++images;
      if (!fs::exists(fs::path(a.dataroot) / sd.filename)) {
        if (!missing++) first_missing = sd.filename;
      }
    }
    o.add("camera_images", std::to_string(images)).add("camera_images_missing", std::to_string(missing));
    if (missing) {
      o.add("first_missing_image", q(first_missing));
      ok = false;
    }
    if (!a.occ_root.empty()) {
      size_t present = 0, gt_missing = 0, read = 0;
      std::string first;
      for (const auto& s : t.samples) {
        std::string p = sw::occ_path(a.occ_root, t.scenes[s.scene].name, s.token);
        if (!fs::exists(p)) {
          if (!gt_missing++) first = p;
          continue;
        }
        ++present;
        if (static_cast<int>(read) < a.read_gt) {
          sw::read_occ3d_labels(p);  // throws a DataError naming the file when invalid
          ++read;
        }
      }
      o.add("occ_gt_present", std::to_string(present)).add("occ_gt_missing", std::to_string(gt_missing));
      o.add("occ_gt_validated", std::to_string(read));
      if (gt_missing) {
        o.add("first_missing_occ_gt", q(first));
        ok = false;
      }
    }
  }
  o.add("ok", ok ? "true" : "false");
  std::cout << o.str() << std::endl;
  return ok ? 0 : 1;
}

int run_inspect(const DataArgs& a) {
  sw::NuScenesTables t = sw::NuScenesTables::load(a.dataroot, a.version);
  int32_t si = t.sample_index(a.token);
  sw::TemporalOptions opt{a.num_frames, a.num_future};
  sw::TemporalSample s = sw::build_temporal_sample(t, si, opt);
  Obj o;
  o.add("token", q(s.token)).add("scene", q(s.scene)).add("frame_idx", std::to_string(s.frame_idx));
  o.add("scene_len", std::to_string(s.scene_len)).add("in_index", s.in_index ? "true" : "false");
  o.add("timestamp", std::to_string(s.timestamp));
  o.add("history_tokens", strs(s.history_tokens)).add("future_tokens", strs(s.future_tokens));
  o.add("lidar2ego", mat(s.lidar2ego)).add("ego2global", mat(s.ego2global));
  std::string cams = "[\n";
  for (size_t i = 0; i < s.cameras.size(); ++i) {
    const auto& c = s.cameras[i];
    Obj co;
    co.add("frame", std::to_string(i / sw::kNumCameras)).add("channel", q(c.channel));
    co.add("sample_token", q(c.sample_token)).add("image", q(c.filename));
    co.add("image_exists", fs::exists(fs::path(a.dataroot) / c.filename) ? "true" : "false");
    co.add("timestamp", std::to_string(c.timestamp));
    co.add("intrinsic", mat(c.intrinsic)).add("sensor2ego", mat(c.sensor2ego)).add("ego2global", mat(c.ego2global));
    co.add("ego2img", mat(c.ego2img));
    cams += "    " + co.inline_str() + (i + 1 < s.cameras.size() ? ",\n" : "\n");
  }
  o.add("cameras", cams + "  ]");
  Eigen::MatrixXd traj(s.traj.size(), 2), wp(s.waypoints.size(), 2);
  for (size_t k = 0; k < s.traj.size(); ++k) {
    traj.row(static_cast<Eigen::Index>(k)) = s.traj[k].transpose();
    wp.row(static_cast<Eigen::Index>(k)) = s.waypoints[k].transpose();
  }
  o.add("ego_fut_traj", mat(traj)).add("ego_fut_waypoints", mat(wp));
  std::string mask = "[";
  for (size_t k = 0; k < s.traj_mask.size(); ++k) mask += (k ? ", " : "") + num(s.traj_mask[k]);
  o.add("ego_fut_mask", mask + "]");
  std::string fut = "[";
  for (size_t k = 0; k < s.fut2cur.size(); ++k) fut += (k ? ", " : "") + mat(s.fut2cur[k]);
  o.add("fut2cur", fut + "]");
  std::string es = "[";
  for (int i = 0; i < sw::kEgoStateDim; ++i) es += (i ? ", " : "") + num(s.ego_state[i]);
  o.add("ego_state", es + "]");
  o.add("ego_state_layout", q("a(3), cmd one-hot [right, left, straight](3), v(3), x_1..x_4 (3 each); LiDAR frame"));
  std::string boxes = "[";
  for (size_t k = 0; k < s.boxes.size(); ++k) boxes += (k ? ", " : "") + std::to_string(s.boxes[k].size());
  o.add("planning_boxes_per_future_frame", boxes + "]");
  if (!a.occ_root.empty()) {
    torch::Tensor occ =
        torch::empty({a.num_future + 1, sw::occ::kGridX, sw::occ::kGridY, sw::occ::kGridZ}, torch::kUInt8);
    std::string counts = "[";
    for (int k = 0; k <= a.num_future; ++k) {
      const std::string& tok = k == 0 ? s.token : s.future_tokens[k - 1];
      sw::Occ3DLabels l = sw::read_occ3d_labels(sw::occ_path(a.occ_root, s.scene, tok), false);
      occ[k].copy_(sw::occ_to_tensor(l));
      counts += (k ? ", " : "") + std::to_string(sw::occ_points(occ[k]).points.size(0));
    }
    torch::Tensor f2c = torch::empty({a.num_future, 4, 4}, torch::kFloat);
    for (int k = 0; k < a.num_future; ++k)
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) f2c[k][r][c] = static_cast<float>(s.fut2cur[k](r, c));
    Obj g;
    g.add("points_per_frame", counts + "]");
    g.add("stacked_points", std::to_string(sw::stacked_gt(occ, f2c, false).points.size(0)));
    g.add("stacked_points_filtered", std::to_string(sw::stacked_gt(occ, f2c, true).points.size(0)));
    o.add("occ_gt", g.inline_str());
  }
  std::cout << o.str() << std::endl;
  return 0;
}

// Build (or reuse) the binary index cache and report the timings of each step.
int run_index(const DataArgs& a, const std::string& cache) {
  using clock = std::chrono::steady_clock;
  auto secs = [](clock::time_point t0) { return std::chrono::duration<double>(clock::now() - t0).count(); };
  const std::string path = cache.empty() ? sw::default_index_cache_path(a.dataroot, a.version) : cache;
  auto t0 = clock::now();
  const std::string stamp = sw::tables_stamp(a.dataroot, a.version);
  Obj o;
  o.add("dataroot", q(a.dataroot)).add("version", q(a.version)).add("cache", q(path));
  sw::NuScenesTables t;
  bool hit = false;
  std::string why = "no cache file";
  try {
    hit = sw::read_index_cache(path, stamp, t);
    if (!hit && fs::exists(path)) why = "the tables changed since the cache was written";
  } catch (const sw::DataError& e) {
    why = e.what();
  }
  if (hit) {
    o.add("from_cache", "true").add("load_seconds", num(secs(t0)));
  } else {
    o.add("from_cache", "false").add("reason", q(why));
    auto t1 = clock::now();
    t = sw::NuScenesTables::load(a.dataroot, a.version);
    o.add("parse_seconds", num(secs(t1)));
    auto t2 = clock::now();
    sw::write_index_cache(t, path, stamp);
    o.add("write_seconds", num(secs(t2)));
  }
  o.add("total_seconds", num(secs(t0)));
  o.add("cache_bytes", std::to_string(fs::file_size(path)));
  o.add("samples", std::to_string(t.samples.size())).add("annotations", std::to_string(t.annotations.size()));
  std::cout << o.str() << std::endl;
  return 0;
}

sw::cli::Register register_data{{"data", "Check a nuScenes/Occ3D dataset folder or inspect one sample",
                       [](CLI::App& app) -> std::function<int()> {
                         app.require_subcommand(1);
                         auto args = std::make_shared<DataArgs>();
                         auto* check = app.add_subcommand(
                             "check", "Load and validate the tables, count samples, check image and GT files "
                                      "(prints one JSON object; exit 1 when files are missing)");
                         add_common(*check, *args);
                         check->add_option("--read-gt", args->read_gt,
                                           "fully read and validate this many GT files (the others: only that "
                                           "they exist)")
                             ->capture_default_str()
                             ->check(sw::cli::at_least(0));
                         check->add_flag("--metadata-only", args->metadata_only, "only the tables: no file checks");
                         auto* inspect = app.add_subcommand(
                             "inspect", "Print the derived temporal sample of one token as one JSON object");
                         add_common(*inspect, *args);
                         inspect->add_option("--token", args->token, "sample token")->required();
                         auto* index = app.add_subcommand(
                             "index", "Build the binary table index cache (data.cache_index), or time its reload "
                                      "when it is up to date (prints one JSON object)");
                         add_tables(*index, *args);
                         auto cache = std::make_shared<std::string>();
                         index->add_option("--cache", *cache, "cache file (default <dataroot>/<version>/sw_index.bin)");
                         return [args, check, index, cache]() {
                           args->version = sw::resolve_table_version(args->dataroot, args->version);
                           // the Occ3D layout keeps the GT next to the tables: check it whenever it is there
                           const fs::path gts = fs::path(args->dataroot) / "gts";
                           if (args->occ_root.empty() && fs::is_directory(gts)) args->occ_root = gts.string();
                           if (check->parsed()) return run_check(*args);
                           if (index->parsed()) return run_index(*args, *cache);
                           return run_inspect(*args);
                         };
                       }}};

}  // namespace
