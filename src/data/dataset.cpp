// Occ3D-nuScenes temporal dataset (see dataset.h).
#include "data/dataset.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <cstring>
#include <set>
#include <sstream>

#include <spdlog/spdlog.h>

#include "core/error.h"
#include "core/strings.h"
#include "data/index_cache.h"
#include "io/npz.h"
#include "data/occ_gt.h"
#include "data/official_splits.h"
#include "data/photometric.h"
#include "data/table_version.h"

namespace sw {

namespace fs = std::filesystem;

std::vector<int32_t> resolve_split(const NuScenesTables& t, const std::string& split) {
  if (split == "all") {
    std::vector<int32_t> all(t.scenes.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
    return all;
  }
  std::string file = split;  // what messages name: the list's file, or the built-in official list
  static const std::set<std::string> official = {"train", "val", "test", "mini_train", "mini_val"};
  bool shipped_list = false;
  std::ifstream from_file;
  std::istringstream built_in;
  if (official.count(split)) {
    // a dataset may bring its own lists (the synthetic world does); else the official nuScenes lists compiled
    // into the program (configs/splits/, from nuscenes-devkit utils/splits.py; data/official_splits.h)
    file = (fs::path(t.dataroot) / "splits" / (split + ".txt")).string();
    if (!fs::exists(file)) {
      const char* text = official_split_list(split);
      SW_CHECK_DATA(text != nullptr, "split '", split, "': ", file, " does not exist and no official list is built in");
      built_in.str(text);
      file = "the built-in official '" + split + "' list (configs/splits/" + split + ".txt)";
      shipped_list = true;
    }
  } else if (!fs::exists(file)) {
    SW_THROW(ConfigError, "split '", split, "': not 'all', an official split name or an existing scene-list file");
  }
  if (!shipped_list) {
    from_file.open(file);
    SW_CHECK_DATA(from_file.good(), "split '", split, "': cannot read ", file);
  }
  std::istream& f = shipped_list ? static_cast<std::istream&>(built_in) : from_file;
  size_t absent = 0;
  std::vector<int32_t> out;
  std::string line;
  size_t lineno = 0;
  while (std::getline(f, line)) {
    ++lineno;
    auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    auto e = line.find_last_not_of(" \t\r");
    std::string name = line.substr(b, e - b + 1);
    int32_t s = t.find_scene_by_name(name);
    if (s < 0 && shipped_list) {
      ++absent;  // an official list on a partial dataset (an extract, a partial download)
      continue;
    }
    if (s < 0)
      SW_THROW(DataError, file, ": line ", lineno, ": scene '", name, "' is not in ", t.dataroot, "/", t.version,
               "/scene.json");
    out.push_back(s);
  }
  if (absent > 0) {
    if (out.empty())
      SW_THROW(DataError, "split '", split, "' (", file, "): none of its ", absent, " scenes is in ", t.dataroot, "/",
               t.version);
    spdlog::warn("split '{}': {} of its {} scenes are not in {}/{}; using the {} present", split, absent,
                 absent + out.size(), t.dataroot, t.version, out.size());
  }
  return out;
}

std::shared_ptr<const NuScenesTables> load_tables(const DataConfig& cfg) {
  std::error_code ec;
  if (!fs::is_directory(fs::path(cfg.dataroot) / cfg.version, ec)) {
    const std::vector<std::string> found = table_versions(cfg.dataroot);
    SW_THROW(DataError, (fs::path(cfg.dataroot) / cfg.version).string(),
             ": nuScenes table folder not found (data.dataroot='", cfg.dataroot, "', data.version='", cfg.version,
             "'; the data root ",
             !fs::is_directory(cfg.dataroot, ec) ? "is not a folder"
             : found.empty()                     ? "has no v1.0-* table folder"
                                                 : "has " + join(found, ", "),
             ")");
  }
  return std::make_shared<NuScenesTables>(load_tables_cached(cfg.dataroot, cfg.version, cfg.cache_index));
}

int32_t require_scene(const NuScenesTables& t, const std::string& name) {
  const int32_t s = t.find_scene_by_name(name);
  if (s >= 0) return s;
  std::vector<std::string> names;
  for (const auto& sc : t.scenes) names.push_back(sc.name);
  const std::string hint = closest_match(name, names);
  constexpr size_t kListed = 12;  // nuScenes trainval has 850 scenes
  const std::vector<std::string> listed(names.begin(),
                                       names.begin() + static_cast<std::ptrdiff_t>(std::min(kListed, names.size())));
  SW_THROW(DataError, "scene '", name, "' is not in ", t.dataroot, "/", t.version,
           hint.empty() ? std::string() : "; did you mean '" + hint + "'?", " (", names.size(),
           names.size() == 1 ? " scene: " : " scenes: ", join(listed, ", "), names.size() > kListed ? ", ..." : "",
           ")");
}

std::string occ_path(const std::string& occ_root, const std::string& scene, const std::string& token) {
  return (fs::path(occ_root) / scene / token / "labels.npz").string();
}

LoadedSample load_sample(const NuScenesTables& t, int32_t sample, const SampleLoadOptions& o, std::mt19937_64& rng) {
  TemporalSample ts = build_temporal_sample(t, sample, o.temporal);
  LoadedSample s;
  s.token = ts.token;
  s.scene = ts.scene;
  s.aug = o.train ? train_augmentation(o.src_h, o.src_w, o.in_h, o.in_w, o.augment.resize_lim[0],
                                       o.augment.resize_lim[1], o.augment.rand_flip, rng)
                  : test_augmentation(o.src_h, o.src_w, o.in_h, o.in_w);
  s.aug.vector_passes = o.vector_resize;
  const Eigen::Matrix4d ida = s.aug.ida();
  const int64_t N = static_cast<int64_t>(ts.cameras.size());
  s.ego2img = torch::empty({N, 4, 4}, torch::kFloat);
  float* e2i = s.ego2img.data_ptr<float>();
  const bool photometric = o.train && o.augment.photometric;
  if (o.load_images) s.images = torch::empty({N, 3, o.in_h, o.in_w}, torch::kFloat);
  const size_t plane = static_cast<size_t>(o.in_h) * static_cast<size_t>(o.in_w);
  for (int64_t i = 0; i < N; ++i) {
    const CameraFrame& cf = ts.cameras[static_cast<size_t>(i)];
    Eigen::Matrix4d m = ida * cf.ego2img;  // double, cast last
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) e2i[i * 16 + r * 4 + c] = static_cast<float>(m(r, c));
    std::string path = (fs::path(t.dataroot) / cf.filename).string();
    s.image_paths.push_back(path);
    if (!o.load_images) continue;
    // decode + Pillow resize/crop/flip of the kept region only (exact), then normalise into the batch slot
    ImageU8 img = load_augmented_image(path, s.aug);
    float* dst = s.images.data_ptr<float>() + static_cast<size_t>(i) * 3 * plane;
    if (photometric) {  // docs/data-eval.md §3.4: on 0..255 RGB floats, an independent draw per image, then normalised
      photometric_normalize_bgr(img.data.data(), plane, draw_photometric(o.augment, rng), kImageMeanRGB,
                                kImageStdRGB, dst);
    } else {
      normalize_image_into(img, dst);
    }
  }
  Eigen::Matrix4d e2l = ts.lidar2ego.inverse();
  s.ego2lidar = torch::empty({4, 4}, torch::kFloat);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) s.ego2lidar[r][c] = static_cast<float>(e2l(r, c));
  s.ego_state = torch::empty({kEgoStateDim}, torch::kFloat);
  if (o.ego_state_table) {
    const auto& row = o.ego_state_table->at(ts.token);
    for (int i = 0; i < kEgoStateDim; ++i) s.ego_state[i] = row[i];
  } else {
    for (int i = 0; i < kEgoStateDim; ++i) s.ego_state[i] = static_cast<float>(ts.ego_state[i]);
  }
  const int64_t F = o.temporal.num_future;
  s.traj = torch::empty({F, 2}, torch::kFloat);
  s.traj_mask = torch::empty({F}, torch::kFloat);
  s.fut2cur = torch::empty({F, 4, 4}, torch::kFloat);
  for (int64_t k = 0; k < F; ++k) {
    s.traj[k][0] = static_cast<float>(ts.traj[k].x());
    s.traj[k][1] = static_cast<float>(ts.traj[k].y());
    s.traj_mask[k] = ts.traj_mask[k];
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) s.fut2cur[k][r][c] = static_cast<float>(ts.fut2cur[k](r, c));
  }
  if (o.load_occ) {
    s.occ = torch::empty({F + 1, occ::kGridX, occ::kGridY, occ::kGridZ}, torch::kUInt8);
    for (int64_t k = 0; k <= F; ++k) {
      const std::string& tok = k == 0 ? ts.token : ts.future_tokens[k - 1];
      Occ3DLabels l = read_occ3d_labels(occ_path(o.occ_root, ts.scene, tok), /*with_masks=*/false);
      std::memcpy(s.occ[k].data_ptr<uint8_t>(), l.semantics.data(), l.semantics.size());
    }
  }
  return s;
}

OccDataset::OccDataset(std::shared_ptr<const NuScenesTables> tables, const DataConfig& cfg,
                       const TemporalOptions& temporal, const std::string& split, bool train)
    : tables_(std::move(tables)) {
  index_ = temporal_index(*tables_, resolve_split(*tables_, split), temporal);
  opts_.temporal = temporal;
  opts_.train = train;
  opts_.occ_root = cfg.occ_root.empty() ? (fs::path(cfg.dataroot) / "gts").string() : cfg.occ_root;
  opts_.src_h = static_cast<int>(cfg.source_size[0]);
  opts_.src_w = static_cast<int>(cfg.source_size[1]);
  opts_.in_h = static_cast<int>(cfg.input_size[0]);
  opts_.in_w = static_cast<int>(cfg.input_size[1]);
  opts_.augment = cfg.augment;
  if (cfg.ego_state == EgoStateSource::kTable) {
    ego_table_ = std::make_shared<EgoStateTable>(EgoStateTable::load(cfg.ego_state_table));
    opts_.ego_state_table = ego_table_.get();
  }
}

size_t OccDataset::filter(const std::function<bool(int32_t)>& keep) {
  const size_t before = index_.size();
  index_.erase(std::remove_if(index_.begin(), index_.end(), [&](int32_t s) { return !keep(s); }), index_.end());
  return before - index_.size();
}

LoadedSample OccDataset::get(size_t i, uint64_t seed) const {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32), static_cast<uint32_t>(i),
                    static_cast<uint32_t>(static_cast<uint64_t>(i) >> 32)};
  std::mt19937_64 rng(seq);
  return load_sample(*tables_, index_.at(i), opts_, rng);
}

}  // namespace sw
