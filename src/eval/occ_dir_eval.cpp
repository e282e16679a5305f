// eval-occ: predictions folder vs Occ3D GT tree (docs/data-eval.md §4, §5.2).
#include "eval/occ_dir_eval.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "core/strings.h"
#include "io/json_writer.h"
#include "io/npz.h"
#include "eval/metric_tables.h"

namespace sw {

namespace fs = std::filesystem;

std::map<std::string, std::string> index_occ3d_gt(const std::string& gt_root) {
  SW_CHECK_DATA(fs::is_directory(gt_root), "GT root '", gt_root, "' is not a folder");
  std::map<std::string, std::string> out;
  auto add = [&](const fs::path& labels) {
    const std::string token = labels.parent_path().filename().string();
    auto [it, fresh] = out.emplace(token, labels.string());
    SW_CHECK_DATA(fresh, "GT token '", token, "' occurs twice: ", it->second, " and ", labels.string());
  };
  // <root>/<token>/labels.npz and <root>/<scene>/<token>/labels.npz
  for (const auto& d1 : fs::directory_iterator(gt_root)) {
    if (!d1.is_directory()) continue;
    if (fs::is_regular_file(d1.path() / "labels.npz")) add(d1.path() / "labels.npz");
    for (const auto& d2 : fs::directory_iterator(d1.path()))
      if (d2.is_directory() && fs::is_regular_file(d2.path() / "labels.npz")) add(d2.path() / "labels.npz");
  }
  SW_CHECK_DATA(!out.empty(), "GT root '", gt_root,
                "' holds no <scene>/<token>/labels.npz or <token>/labels.npz (is it the Occ3D gts/ folder?)");
  return out;
}

std::map<std::string, std::string> index_predictions(const std::string& pred_dir) {
  SW_CHECK_DATA(fs::is_directory(pred_dir), "prediction folder '", pred_dir, "' is not a folder");
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(pred_dir))
    if (e.is_regular_file() && e.path().extension() == ".npz") out.emplace(e.path().stem().string(), e.path().string());
  if (out.empty()) {
    const OccHorizonFolders h = find_horizon_folders(pred_dir);
    SW_CHECK_DATA(h.offsets.empty(), "prediction folder '", pred_dir, "' holds no <token>.npz files but the "
                  "per-horizon folders '", (fs::path(h.root) / "<k>").string(), "/' (k = ", h.offsets.front(), " .. ",
                  h.offsets.back(), ", key-frame offsets; each <token>.npz there is the forecast of key frame c+k)");
    SW_THROW(DataError, "prediction folder '", pred_dir, "' holds no <token>.npz files (nor predictions/<k>/ "
             "folders, k = key-frame offset, as `eval --save-predictions` and `infer` write)");
  }
  return out;
}

OccHorizonFolders find_horizon_folders(const std::string& pred_dir) {
  OccHorizonFolders out;
  for (const fs::path& root : {fs::path(pred_dir) / "predictions", fs::path(pred_dir)}) {
    if (!fs::is_directory(root)) continue;
    for (int64_t k = 0; k <= 6; ++k)
      if (fs::is_directory(root / std::to_string(k))) out.offsets.push_back(k);
    if (!out.offsets.empty()) {
      out.root = root.string();
      return out;
    }
  }
  return out;
}

torch::Tensor read_prediction_npz(const std::string& path) {
  const NpyArray a = read_npy_member(path, "semantics");
  const std::string what = path + " member 'semantics'";
  SW_CHECK_DATA(a.shape == std::vector<int64_t>({occ::kGridX, occ::kGridY, occ::kGridZ}), what,
                ": expected shape (200, 200, 16), got ", a.shape_str());
  SW_CHECK_DATA(!a.fortran_order, what, ": Fortran-order arrays are not accepted (expected C order)");
  torch::ScalarType st;
  if (a.descr == "|u1") st = torch::kUInt8;
  else if (a.descr == "<i4") st = torch::kInt32;
  else if (a.descr == "<i8") st = torch::kInt64;
  else SW_THROW(DataError, what, ": dtype '", a.descr, "' is not an integer label type (|u1, <i4 or <i8)");
  SW_CHECK_DATA(a.data.size() == static_cast<size_t>(occ::kGridVoxels) * torch::elementSize(st), what, ": ",
                a.data.size(), " data bytes for ", occ::kGridVoxels, " voxels of ", a.descr);
  torch::Tensor t = torch::empty({occ::kGridX, occ::kGridY, occ::kGridZ}, st);
  std::memcpy(t.data_ptr(), a.data.data(), a.data.size());
  const int64_t lo = t.min().item<int64_t>(), hi = t.max().item<int64_t>();
  SW_CHECK_DATA(lo >= 0 && hi <= occ::kFree, what, ": labels must be in 0..17 (17 = free), found ", lo, " .. ", hi);
  return t.to(torch::kUInt8);
}

namespace {
torch::Tensor to_tensor(const std::vector<uint8_t>& v) {
  return torch::from_blob(const_cast<uint8_t*>(v.data()), {occ::kGridX, occ::kGridY, occ::kGridZ}, torch::kUInt8)
      .clone();
}

torch::Tensor mask_of(const Occ3DLabels& gt, VisibilityMask mask) {
  if (mask == VisibilityMask::kCamera) return to_tensor(gt.mask_camera);
  if (mask == VisibilityMask::kLidar) return to_tensor(gt.mask_lidar);
  return {};
}

std::string first_five(const std::vector<std::string>& v) {
  std::vector<std::string> shown(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(std::min<size_t>(5, v.size())));
  return join(shown, ", ") + (v.size() > 5 ? ", ..." : "");
}

}  // namespace

OccDirEvalResult evaluate_occ_dir(const std::string& pred_dir, const std::string& gt_root, VisibilityMask mask) {
  const auto preds = index_predictions(pred_dir);
  const auto gts = index_occ3d_gt(gt_root);
  std::vector<std::string> unknown;
  for (const auto& [token, path] : preds)
    if (!gts.count(token)) unknown.push_back(token);
  if (!unknown.empty()) {
    SW_THROW(DataError, unknown.size(), " of ", preds.size(), " predictions in '", pred_dir,
             "' have no GT frame under '", gt_root, "': ", first_five(unknown));
  }
  OccDirEvalResult r;
  r.mask = mask;
  r.num_pred = static_cast<int64_t>(preds.size());
  r.num_gt = static_cast<int64_t>(gts.size());
  for (const auto& [token, gt_path] : gts)
    if (!preds.count(token)) r.gt_without_pred.push_back(token);
  const bool need_masks = mask != VisibilityMask::kNone;
  for (const auto& [token, pred_path] : preds) {
    const Occ3DLabels gt = read_occ3d_labels(gts.at(token), need_masks);
    const torch::Tensor pred = read_prediction_npz(pred_path);
    r.confusion.add(to_tensor(gt.semantics), pred, mask_of(gt, mask), "token " + token);
  }
  return r;
}

std::string occ_result_json(const OccDirEvalResult& r) {
  const auto iou = r.confusion.per_class_iou();
  json::Writer w;
  w.begin_object();
  w.member("protocol", occ_protocol(r.mask)).member("mask", choice_name(r.mask)).member("units", "percent");
  w.key("miou").number(100 * r.confusion.miou(), 17);
  w.key("iou").number(100 * r.confusion.geometric_iou(), 17);
  w.key("per_class_iou").begin_object(json::Writer::Layout::kInline);
  for (int64_t c = 0; c < occ::kNumLabels - 1; ++c)
    w.key(occ::kLabelNames[static_cast<size_t>(c)]).number(100 * iou[static_cast<size_t>(c)], 17);
  w.end_object();
  w.member("num_samples", r.confusion.num_samples()).member("num_pred", r.num_pred).member("num_gt", r.num_gt);
  w.member("num_gt_without_pred", r.gt_without_pred.size());
  return w.end_object().str();
}

OccHorizonsResult evaluate_occ_horizons(const OccHorizonFolders& layout, const std::vector<int64_t>& offsets,
                                        const std::string& gt_root, const NuScenesTables& tables,
                                        VisibilityMask mask) {
  SW_CHECK(!offsets.empty(), "evaluate_occ_horizons: no offset to score");
  for (auto k : offsets)
    SW_CHECK_DATA(std::find(layout.offsets.begin(), layout.offsets.end(), k) != layout.offsets.end(), "'",
                  layout.root, "' has no folder ", k, "/ (horizon ", horizon_label(k), ")");
  const auto gts = index_occ3d_gt(gt_root);
  OccHorizonsResult r;
  r.mask = mask;
  r.num_gt = static_cast<int64_t>(gts.size());
  r.model = ForecastOccEvaluator(offsets);
  r.has_copy = std::find(layout.offsets.begin(), layout.offsets.end(), 0) != layout.offsets.end();
  if (r.has_copy) r.copy = ForecastOccEvaluator(offsets);
  const fs::path root(layout.root);
  std::map<std::string, std::string> current;  // <root>/0/: the copy baseline's predictions
  if (r.has_copy) current = index_predictions((root / "0").string());
  // c -> c+k through the scene's key frames; every token is checked before any grid is read
  struct Job {
    int64_t k;
    std::string token, pred, gt;
  };
  std::vector<Job> jobs;
  bool all_have_current = r.has_copy;
  for (auto k : offsets) {
    const std::string dir = (root / std::to_string(k)).string();
    const auto preds = index_predictions(dir);
    r.num_pred[k] = static_cast<int64_t>(preds.size());
    int64_t& past_end = r.past_scene_end[k];
    std::vector<std::string> unknown, no_gt;
    for (const auto& [token, path] : preds) {
      const int32_t si = tables.find_sample(token);
      if (si < 0) {
        unknown.push_back(token);
        continue;
      }
      const NuSample& smp = tables.samples[static_cast<size_t>(si)];
      const auto& scene = tables.scenes[static_cast<size_t>(smp.scene)].samples;
      const int64_t target = smp.frame_idx + k;
      if (target >= static_cast<int64_t>(scene.size())) {
        ++past_end;
        continue;
      }
      const std::string& gt_token = tables.samples[static_cast<size_t>(scene[static_cast<size_t>(target)])].token;
      if (!gts.count(gt_token)) no_gt.push_back(token + " (frame c+" + std::to_string(k) + " = " + gt_token + ")");
      if (!current.count(token)) all_have_current = false;
      jobs.push_back({k, token, path, gt_token});
    }
    SW_CHECK_DATA(unknown.empty(), unknown.size(), " of ", preds.size(), " predictions in '", dir,
                  "' are not key frames of the nuScenes tables: ", first_five(unknown));
    SW_CHECK_DATA(no_gt.empty(), no_gt.size(), " of ", preds.size(), " predictions in '", dir,
                  "' have no GT frame under '", gt_root, "': ", first_five(no_gt));
  }
  r.has_copy = all_have_current;  // the baseline needs the current-frame prediction of every scored token
  const bool need_masks = mask != VisibilityMask::kNone;
  for (const Job& j : jobs) {
    const Occ3DLabels gt = read_occ3d_labels(gts.at(j.gt), need_masks);
    const torch::Tensor g = to_tensor(gt.semantics), m = mask_of(gt, mask);
    const std::string what = "token " + j.token + " at " + horizon_label(j.k);
    const torch::Tensor pred = read_prediction_npz(j.pred);
    r.model.add(j.k, g, pred, m, what);
    if (r.has_copy) r.copy.add(j.k, g, j.k == 0 ? pred : read_prediction_npz(current.at(j.token)), m, what + " (copy)");
  }
  return r;
}

std::string occ_horizons_json(const OccHorizonsResult& r) {
  using Layout = json::Writer::Layout;
  json::Writer w;
  auto pct = [&w](double v) -> json::Writer& { return w.number(100 * v, 17); };
  w.begin_object();
  w.member("protocol", occ_protocol(r.mask)).member("mask", choice_name(r.mask)).member("units", "percent");
  w.key("horizons").begin_object();
  for (auto k : r.model.offsets()) {
    const OccConfusion& c = r.model.at(k);
    const auto iou = c.per_class_iou();
    w.key(horizon_key(k)).begin_object(Layout::kInline).member("offset", k);
    w.key("miou");
    pct(c.miou()).key("iou");
    pct(c.geometric_iou()).key("per_class_iou").begin_object();
    for (int64_t cl = 0; cl < occ::kNumLabels - 1; ++cl) {
      w.key(occ::kLabelNames[static_cast<size_t>(cl)]);
      pct(iou[static_cast<size_t>(cl)]);
    }
    w.end_object().member("num_samples", c.num_samples()).member("num_pred", r.num_pred.at(k));
    w.member("num_past_scene_end", r.past_scene_end.at(k)).end_object();
  }
  w.end_object().key("miou_avg");
  pct(r.model.average_miou()).key("iou_avg");
  pct(r.model.average_iou());
  auto baseline = [&](const char* key, const ForecastOccEvaluator& e) {
    w.key(key).begin_object(Layout::kInline);
    for (const int64_t k : e.offsets()) {
      const OccConfusion& c = e.at(k);
      w.key(horizon_key(k)).begin_object().key("miou");
      pct(c.miou()).key("iou");
      pct(c.geometric_iou()).end_object();
    }
    w.key("avg").begin_object().key("miou");
    pct(e.average_miou()).key("iou");
    pct(e.average_iou()).end_object().end_object();
  };
  if (r.has_copy) baseline("baseline_copy", r.copy);
  baseline("baseline_most_frequent", occ_most_frequent_baseline(r.model).scores);
  w.member("num_gt", r.num_gt);
  return w.end_object().str();
}

}  // namespace sw
