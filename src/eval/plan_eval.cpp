// eval-plan: GT waypoints + ST-P3 obstacle maps from the nuScenes tables (docs/data-eval.md §5.4).
#include "eval/plan_eval.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "io/json.h"
#include "io/json_writer.h"

namespace sw {

const char* plan_frame_name(PlanFrame f) {
  return f == PlanFrame::kLidar ? "lidar" : f == PlanFrame::kEgo ? "ego" : "unknown";
}

PlanFrame parse_plan_frame(const std::string& name, const std::string& what) {
  if (name == "lidar") return PlanFrame::kLidar;
  if (name == "ego") return PlanFrame::kEgo;
  SW_THROW(ConfigError, what, ": frame must be \"lidar\" or \"ego\", got \"", name, "\"");
}

namespace {

std::map<std::string, torch::Tensor> read_token_waypoints(const json::Document& doc, const json::Value& obj,
                                                          const std::string& path) {
  SW_CHECK_DATA(obj.type == json::Type::Object, path, ": expected a JSON object {token: [[x, y] x 6]}, got ",
                json::type_name(obj.type), " (", doc.where(obj.offset), ")");
  std::map<std::string, torch::Tensor> out;
  for (const auto& [key, v] : obj.members) {
    const std::string token(key);
    SW_CHECK_DATA(v.type == json::Type::Array && v.items.size() >= 6, path, ": token ", token,
                  ": expected a list of >= 6 [x, y] positions (", doc.where(v.offset), ")");
    torch::Tensor t = torch::empty({static_cast<int64_t>(v.items.size()), 2}, torch::kFloat32);
    auto a = t.accessor<float, 2>();
    for (size_t i = 0; i < v.items.size(); ++i) {
      const json::Value& p = v.items[i];
      SW_CHECK_DATA(p.type == json::Type::Array && p.items.size() >= 2 && p.items[0].type == json::Type::Number &&
                        p.items[1].type == json::Type::Number,
                    path, ": token ", token, " step ", i, ": expected [x, y] numbers (", doc.where(p.offset), ")");
      a[static_cast<int64_t>(i)][0] = static_cast<float>(p.items[0].number);
      a[static_cast<int64_t>(i)][1] = static_cast<float>(p.items[1].number);
    }
    SW_CHECK_DATA(out.emplace(token, t).second, path, ": token ", token, " occurs twice");
  }
  SW_CHECK_DATA(!out.empty(), path, ": no predictions");
  return out;
}

std::string header_string(const json::Document& doc, const json::Value& root, const char* key,
                          const std::string& path) {
  const json::Value* v = root.find(key);
  SW_CHECK_DATA(v != nullptr, path, ": the header has no \"", key, "\" (docs/evaluation.md, trajectory files)");
  SW_CHECK_DATA(v->type == json::Type::String, path, ": \"", key, "\" must be a string (", doc.where(v->offset),
                ")");
  return std::string(v->str);
}

}  // namespace

PlanFile read_plan_file(const std::string& path) {
  const json::Document doc = json::Document::from_file(path);
  const json::Value& root = doc.root();
  SW_CHECK_DATA(root.type == json::Type::Object, path,
                ": expected a JSON object ({\"frame\": ..., \"trajectories\": {token: [[x, y] x 6]}} or "
                "{token: [[x, y] x 6]}), got ",
                json::type_name(root.type));
  PlanFile f;
  const json::Value* traj = root.find("trajectories");
  if (traj == nullptr && root.find("frame") == nullptr) {  // header-less form
    f.waypoints = read_token_waypoints(doc, root, path);
    return f;
  }
  SW_CHECK_DATA(traj != nullptr, path, ": has a \"frame\" but no \"trajectories\" object {token: [[x, y] x 6]}");
  for (const auto& [key, v] : root.members) {
    const std::string k(key);
    SW_CHECK_DATA(k == "frame" || k == "units" || k == "waypoints" || k == "step_s" || k == "trajectories", path,
                  ": unknown header key \"", k, "\" (known: frame, units, waypoints, step_s, trajectories; ",
                  doc.where(v.offset), ")");
  }
  const std::string frame = header_string(doc, root, "frame", path);
  SW_CHECK_DATA(frame == "lidar" || frame == "ego", path, ": \"frame\" must be \"lidar\" (current LiDAR frame, "
                "x right, y forward) or \"ego\" (current ego frame, x forward, y left), got \"", frame, "\"");
  f.frame = frame == "lidar" ? PlanFrame::kLidar : PlanFrame::kEgo;
  if (root.find("units")) {
    const std::string units = header_string(doc, root, "units", path);
    SW_CHECK_DATA(units == "m", path, ": \"units\" must be \"m\", got \"", units, "\"");
  }
  if (root.find("waypoints")) {
    const std::string w = header_string(doc, root, "waypoints", path);
    SW_CHECK_DATA(w == "cumulative" || w == "per_step", path,
                  ": \"waypoints\" must be \"cumulative\" (positions) or \"per_step\" (displacements), got \"",
                  w, "\"");
    f.per_step = w == "per_step";
  }
  if (const json::Value* st = root.find("step_s")) {
    SW_CHECK_DATA(st->type == json::Type::Number && std::abs(st->number - 0.5) < 1e-9, path,
                  ": \"step_s\" must be 0.5 (the key-frame interval the planning metric assumes; ",
                  doc.where(st->offset), ")");
  }
  f.waypoints = read_token_waypoints(doc, *traj, path);
  if (f.per_step)
    for (auto& [token, wp] : f.waypoints) wp = torch::cumsum(wp, 0);
  return f;
}

std::map<std::string, torch::Tensor> read_plan_predictions(const std::string& path) {
  return read_plan_file(path).waypoints;
}

void write_plan_file(const std::string& path, const std::map<std::string, torch::Tensor>& waypoints,
                     PlanFrame frame) {
  SW_CHECK(frame != PlanFrame::kUnknown, "write_plan_file: the frame must be lidar or ego");
  std::ofstream js(path);
  SW_CHECK_DATA(js.good(), "cannot write '", path, "'");
  json::Writer w;
  w.begin_object().member("frame", plan_frame_name(frame)).member("units", "m").member("waypoints", "cumulative");
  w.key("step_s").number(0.5).key("trajectories").begin_object();
  for (const auto& [token, wp] : waypoints) {
    const auto a = wp.to(torch::kCPU, torch::kFloat).contiguous();
    SW_CHECK(a.dim() == 2 && a.size(1) >= 2, "write_plan_file: token ", token, ": expected (S, 2) waypoints, got ",
             a.sizes());
    const auto acc = a.accessor<float, 2>();
    w.key(token).begin_array();
    for (int64_t s = 0; s < a.size(0); ++s)
      w.begin_array().number(acc[s][0], 9).number(acc[s][1], 9).end_array();  // 9 digits: float32 round trip
    w.end_array();
  }
  js << w.end_object().end_object().str();
  SW_CHECK_DATA(js.good(), "error writing '", path, "'");
}

torch::Tensor plan_lidar_to_ego(const torch::Tensor& wp_lidar, const Eigen::Matrix4d& lidar2ego) {
  SW_CHECK(wp_lidar.dim() == 2 && wp_lidar.size(1) == 2, "plan_lidar_to_ego: expected (S, 2), got ", wp_lidar.sizes());
  const auto in = wp_lidar.to(torch::kCPU, torch::kFloat64).contiguous();
  const auto a = in.accessor<double, 2>();
  torch::Tensor out = torch::empty({in.size(0), 2}, torch::kFloat64);
  auto o = out.accessor<double, 2>();
  for (int64_t s = 0; s < in.size(0); ++s) {
    const Eigen::Vector4d p = lidar2ego * Eigen::Vector4d(a[s][0], a[s][1], 0.0, 1.0);  // waypoints lie at LiDAR z = 0
    o[s][0] = p.x();
    o[s][1] = p.y();
  }
  return out.to(torch::kFloat32);
}

torch::Tensor plan_ego_to_lidar(const torch::Tensor& wp_ego, const Eigen::Matrix4d& lidar2ego) {
  SW_CHECK(wp_ego.dim() == 2 && wp_ego.size(1) == 2, "plan_ego_to_lidar: expected (S, 2), got ", wp_ego.sizes());
  // ego (x, y) = A (x_l, y_l) + t: the x, y rows of lidar2ego on the LiDAR z = 0 plane, solved exactly
  const Eigen::Matrix2d A = lidar2ego.block<2, 2>(0, 0);
  SW_CHECK_DATA(std::abs(A.determinant()) > 1e-6, "the LIDAR_TOP calibration maps its z = 0 plane onto a vertical "
                "plane of the ego frame (determinant of the x, y block ", A.determinant(),
                "): ego-frame waypoints cannot be mapped into the LiDAR frame");
  const Eigen::Matrix2d Ai = A.inverse();
  const Eigen::Vector2d t = lidar2ego.block<2, 1>(0, 3);
  const auto in = wp_ego.to(torch::kCPU, torch::kFloat64).contiguous();
  const auto a = in.accessor<double, 2>();
  torch::Tensor out = torch::empty({in.size(0), 2}, torch::kFloat64);
  auto o = out.accessor<double, 2>();
  for (int64_t s = 0; s < in.size(0); ++s) {
    const Eigen::Vector2d p = Ai * (Eigen::Vector2d(a[s][0], a[s][1]) - t);
    o[s][0] = p.x();
    o[s][1] = p.y();
  }
  return out.to(torch::kFloat32);
}

std::vector<std::string> read_token_list(const std::string& path) {
  std::ifstream f(path);
  SW_CHECK_DATA(f.good(), "cannot open token list '", path, "'");
  std::vector<std::string> out;
  std::string line;
  while (std::getline(f, line)) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const auto e = line.find_last_not_of(" \t\r");
    out.push_back(line.substr(b, e - b + 1));
  }
  SW_CHECK_DATA(!out.empty(), path, ": token list is empty");
  return out;
}

namespace {
bool stp3_category(const std::string& cat) {
  // ST-P3: 'vehicle' in category_name or 'human' in category_name
  return cat.find("vehicle") != std::string::npos || cat.find("human") != std::string::npos;
}
}  // namespace

std::set<std::string> stp3_seen_instances(const NuScenesTables& t, const TemporalSample& s, int receptive_field) {
  std::set<std::string> seen;
  const NuScene& scene = t.scenes[t.samples[s.sample].scene];
  const int32_t c = s.frame_idx;
  for (int32_t f = std::max(0, c - receptive_field + 1); f <= c; ++f) {
    for (int32_t ai : t.samples[scene.samples[f]].anns) {
      const NuAnnotation& a = t.annotations[ai];
      if (a.visibility_token == "1") continue;  // ST-P3 FILTER_INVISIBLE_VEHICLES (past / present frames only)
      if (!stp3_category(t.category_of(a))) continue;
      seen.insert(t.instances[a.instance].token);
    }
  }
  return seen;
}

torch::Tensor stp3_obstacle_maps(const TemporalSample& s, const std::set<std::string>& seen) {
  std::vector<torch::Tensor> maps;
  for (const auto& frame : s.boxes) {
    std::vector<BevBox> boxes;
    for (const PlanningBox& b : frame) {
      if (!seen.count(b.instance_token) || !stp3_category(b.category)) continue;
      boxes.push_back({b.center.x(), b.center.y(), b.size.x(), b.size.y(), b.yaw});
    }
    maps.push_back(rasterize_obstacles(boxes));
  }
  return torch::stack(maps);
}

PlanEvalReport evaluate_planning(const NuScenesTables& t, const std::map<std::string, torch::Tensor>& preds,
                                 const std::vector<std::string>& filter, const PlanningOptions& opts,
                                 PlanFrame frame) {
  SW_CHECK(frame != PlanFrame::kUnknown, "evaluate_planning: the frame of the predictions is unknown");
  PlanEvalReport rep;
  rep.num_pred = static_cast<int64_t>(preds.size());
  rep.num_filter = static_cast<int64_t>(filter.size());
  std::vector<std::string> tokens;
  if (filter.empty()) {
    for (const auto& kv : preds) tokens.push_back(kv.first);
  } else {
    std::set<std::string> fset(filter.begin(), filter.end());
    for (const auto& tok : filter)
      if (preds.count(tok)) tokens.push_back(tok);
      else ++rep.filter_without_pred;
    for (const auto& kv : preds) rep.pred_outside_filter += fset.count(kv.first) ? 0 : 1;
  }
  SW_CHECK_DATA(!tokens.empty(), "no token to evaluate: none of the ", filter.size(),
                " filter tokens has a prediction");
  PlanningEvaluator ev(opts);
  TemporalOptions topt;  // 5 frames, 6 future
  for (const auto& tok : tokens) {
    const int32_t si = t.sample_index(tok);
    const TemporalSample s = build_temporal_sample(t, si, topt);
    for (float m : s.traj_mask)
      SW_CHECK_DATA(m > 0, "token ", tok, " (", s.scene, " frame ", s.frame_idx, " of ", s.scene_len,
                    ") has fewer than 6 future key frames; planning GT is undefined");
    torch::Tensor gt = torch::empty({6, 2}, torch::kFloat32);
    for (int k = 0; k < 6; ++k) {
      gt[k][0] = static_cast<float>(s.waypoints[static_cast<size_t>(k)].x());
      gt[k][1] = static_cast<float>(s.waypoints[static_cast<size_t>(k)].y());
    }
    const torch::Tensor& p = preds.at(tok);
    const torch::Tensor pred_lidar =
        frame == PlanFrame::kEgo ? plan_ego_to_lidar(p.narrow(1, 0, 2), s.lidar2ego) : p;
    ev.add(pred_lidar, gt, stp3_obstacle_maps(s, stp3_seen_instances(t, s)), "token " + tok);
  }
  rep.result = ev.result();
  return rep;
}

std::string plan_result_json(const PlanEvalReport& r) {
  const PlanningResult& p = r.result;
  json::Writer w;
  w.begin_object().member("protocol", std::string("ST-P3 planning metric (AD-MLP deps/stp3 PlanningMetric") +
                                          (p.admlp_variant ? ", PlanningMetric_3 variant" : "") +
                                          "), regenerated GT-box obstacle maps");
  w.key("units").begin_object(json::Writer::Layout::kInline).member("l2", "m").member("col", "percent").end_object();
  for (const char* proto : {"stp3", "uniad"}) {
    const bool st = std::string(proto) == "stp3";
    w.key(proto).begin_object(json::Writer::Layout::kInline);
    for (const auto& h : p.horizons) {
      const std::string t = std::to_string(h.seconds) + "s";
      w.key("l2_" + t).number(st ? h.l2_stp3 : h.l2_uniad, 17);
      w.key("col_" + t).number(100 * (st ? h.col_stp3 : h.col_uniad), 17);
      w.key("obj_col_" + t).number(100 * (st ? h.obj_col_stp3 : h.obj_col_uniad), 17);
    }
    w.key("l2_avg").number(st ? p.avg_l2_stp3() : p.avg_l2_uniad(), 17);
    w.key("col_avg").number(100 * (st ? p.avg_col_stp3() : p.avg_col_uniad()), 17).end_object();
  }
  w.member("num_samples", p.num_samples).member("num_pred", r.num_pred).member("num_filter", r.num_filter);
  w.member("filter_without_pred", r.filter_without_pred).member("pred_outside_filter", r.pred_outside_filter);
  return w.end_object().str();
}

}  // namespace sw
