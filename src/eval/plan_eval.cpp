// eval-plan: GT waypoints + ST-P3 obstacle maps from the nuScenes tables (data-eval-spec 5.4).
#include "eval/plan_eval.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "data/json.h"

namespace sw {

std::map<std::string, torch::Tensor> read_plan_predictions(const std::string& path) {
  const json::Document doc = json::Document::from_file(path);
  const json::Value& root = doc.root();
  SW_CHECK_DATA(root.type == json::Type::Object, path, ": expected a JSON object {token: [[x, y] x 6]}, got ",
                json::type_name(root.type));
  std::map<std::string, torch::Tensor> out;
  for (const auto& [key, v] : root.members) {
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
                                 const std::vector<std::string>& filter, const PlanningOptions& opts) {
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
    ev.add(preds.at(tok), gt, stp3_obstacle_maps(s, stp3_seen_instances(t, s)), "token " + tok);
  }
  rep.result = ev.result();
  return rep;
}

std::string plan_result_json(const PlanEvalReport& r) {
  auto num = [](double v) {
    if (!std::isfinite(v)) return std::string("null");
    std::ostringstream os;
    os.precision(17);
    os << v;
    return os.str();
  };
  std::ostringstream os;
  const PlanningResult& p = r.result;
  os << "{\n  \"protocol\": \"ST-P3 planning metric (AD-MLP deps/stp3 PlanningMetric"
     << (p.admlp_variant ? ", PlanningMetric_3 variant" : "") << "), regenerated GT-box obstacle maps\",\n";
  os << "  \"units\": {\"l2\": \"m\", \"col\": \"percent\"},\n";
  for (const char* proto : {"stp3", "uniad"}) {
    const bool st = std::string(proto) == "stp3";
    os << "  \"" << proto << "\": {";
    for (const auto& h : p.horizons) {
      os << "\"l2_" << h.seconds << "s\": " << num(st ? h.l2_stp3 : h.l2_uniad) << ", \"col_" << h.seconds
         << "s\": " << num(100 * (st ? h.col_stp3 : h.col_uniad)) << ", \"obj_col_" << h.seconds
         << "s\": " << num(100 * (st ? h.obj_col_stp3 : h.obj_col_uniad)) << ", ";
    }
    os << "\"l2_avg\": " << num(st ? p.avg_l2_stp3() : p.avg_l2_uniad())
       << ", \"col_avg\": " << num(100 * (st ? p.avg_col_stp3() : p.avg_col_uniad())) << "},\n";
  }
  os << "  \"num_samples\": " << p.num_samples << ",\n  \"num_pred\": " << r.num_pred
     << ",\n  \"num_filter\": " << r.num_filter << ",\n  \"filter_without_pred\": " << r.filter_without_pred
     << ",\n  \"pred_outside_filter\": " << r.pred_outside_filter << "\n}\n";
  return os.str();
}

}  // namespace sw
