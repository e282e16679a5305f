// eval-occ: predictions folder vs Occ3D GT tree (data-eval-spec 4, 5.2).
#include "eval/occ_dir_eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "core/error.h"
#include "core/strings.h"
#include "data/npz.h"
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
  SW_CHECK_DATA(!out.empty(), "prediction folder '", pred_dir, "' holds no <token>.npz files");
  return out;
}

torch::Tensor read_prediction_npz(const std::string& path) {
  const NpyArray a = read_npy_member(path, "semantics");
  const std::string what = path + " member 'semantics'";
  SW_CHECK_DATA(a.shape == std::vector<int64_t>({kOccX, kOccY, kOccZ}), what, ": expected shape (200, 200, 16), got ",
                a.shape_str());
  SW_CHECK_DATA(!a.fortran_order, what, ": Fortran-order arrays are not accepted (expected C order)");
  torch::ScalarType st;
  if (a.descr == "|u1") st = torch::kUInt8;
  else if (a.descr == "<i4") st = torch::kInt32;
  else if (a.descr == "<i8") st = torch::kInt64;
  else SW_THROW(DataError, what, ": dtype '", a.descr, "' is not an integer label type (|u1, <i4 or <i8)");
  SW_CHECK_DATA(a.data.size() == static_cast<size_t>(kOccVoxels) * torch::elementSize(st), what, ": ",
                a.data.size(), " data bytes for ", kOccVoxels, " voxels of ", a.descr);
  torch::Tensor t = torch::empty({kOccX, kOccY, kOccZ}, st);
  std::memcpy(t.data_ptr(), a.data.data(), a.data.size());
  const int64_t lo = t.min().item<int64_t>(), hi = t.max().item<int64_t>();
  SW_CHECK_DATA(lo >= 0 && hi <= kOccFree, what, ": labels must be in 0..17 (17 = free), found ", lo, " .. ", hi);
  return t.to(torch::kUInt8);
}

namespace {
torch::Tensor to_tensor(const std::vector<uint8_t>& v) {
  return torch::from_blob(const_cast<uint8_t*>(v.data()), {kOccX, kOccY, kOccZ}, torch::kUInt8).clone();
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\', o += c;
    else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", c);
      o += buf;
    } else o += c;
  }
  return o + "\"";
}
}  // namespace

OccDirEvalResult evaluate_occ_dir(const std::string& pred_dir, const std::string& gt_root, const std::string& mask) {
  SW_CHECK(mask == "none" || mask == "camera" || mask == "lidar", "mask must be none, camera or lidar, got '", mask,
           "'");
  const auto preds = index_predictions(pred_dir);
  const auto gts = index_occ3d_gt(gt_root);
  std::vector<std::string> unknown;
  for (const auto& [token, path] : preds)
    if (!gts.count(token)) unknown.push_back(token);
  if (!unknown.empty()) {
    std::vector<std::string> shown(unknown.begin(), unknown.begin() + std::min<size_t>(5, unknown.size()));
    SW_THROW(DataError, unknown.size(), " of ", preds.size(), " predictions in '", pred_dir,
             "' have no GT frame under '", gt_root, "': ", join(shown, ", "), unknown.size() > 5 ? ", ..." : "");
  }
  OccDirEvalResult r;
  r.mask = mask;
  r.num_pred = static_cast<int64_t>(preds.size());
  r.num_gt = static_cast<int64_t>(gts.size());
  for (const auto& [token, gt_path] : gts)
    if (!preds.count(token)) r.gt_without_pred.push_back(token);
  const bool need_masks = mask != "none";
  for (const auto& [token, pred_path] : preds) {
    const Occ3DLabels gt = read_occ3d_labels(gts.at(token), need_masks);
    const torch::Tensor pred = read_prediction_npz(pred_path);
    torch::Tensor m;
    if (mask == "camera") m = to_tensor(gt.mask_camera);
    else if (mask == "lidar") m = to_tensor(gt.mask_lidar);
    r.confusion.add(to_tensor(gt.semantics), pred, m, "token " + token);
  }
  return r;
}

std::string occ_result_json(const OccDirEvalResult& r) {
  const auto iou = r.confusion.per_class_iou();
  std::ostringstream os;
  os << "{\n  \"protocol\": " << json_string(occ_protocol(r.mask)) << ",\n";
  os << "  \"mask\": " << json_string(r.mask) << ",\n";
  os << "  \"units\": \"percent\",\n";
  os << "  \"miou\": " << json_number(100 * r.confusion.miou()) << ",\n";
  os << "  \"iou\": " << json_number(100 * r.confusion.geometric_iou()) << ",\n";
  os << "  \"per_class_iou\": {";
  for (int64_t c = 0; c < kOccNumClasses - 1; ++c)
    os << (c ? ", " : "") << json_string(occ_class_names()[static_cast<size_t>(c)]) << ": "
       << json_number(100 * iou[static_cast<size_t>(c)]);
  os << "},\n";
  os << "  \"num_samples\": " << r.confusion.num_samples() << ",\n";
  os << "  \"num_pred\": " << r.num_pred << ",\n";
  os << "  \"num_gt\": " << r.num_gt << ",\n";
  os << "  \"num_gt_without_pred\": " << r.gt_without_pred.size() << "\n}\n";
  return os.str();
}

}  // namespace sw
