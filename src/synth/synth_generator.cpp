// Dataset writer of `sparseworld synth` (see synth_generator.h, docs/synth.md).
#include "synth/synth_generator.h"

#include <spdlog/spdlog.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <random>
#include <thread>

#include "core/error.h"
#include "core/strings.h"
#include "io/files.h"
#include "io/json.h"
#include "io/json_writer.h"
#include "synth/synth_io.h"

namespace sw::synth {

namespace fs = std::filesystem;

namespace {

constexpr const char* kLidar = "LIDAR_TOP";

uint64_t fnv64(const std::string& s) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ULL;
  return h;
}

std::string num(double v) {
  if (std::abs(v) < 1e-12) v = 0.0;  // no "-0"
  return format_double(v);
}

std::string vec_json(std::initializer_list<double> v) {
  std::string s = "[";
  bool first = true;
  for (double x : v) s += (first ? "" : ", ") + num(x), first = false;
  return s + "]";
}

std::string quat_json(const Mat3& R) {
  auto q = mat_to_quat(R);
  return vec_json({q[0], q[1], q[2], q[3]});
}

std::string str_json(const std::string& s) { return json::quote(s); }

/// Accumulates the records of one table as a JSON array, one record a line; each field is (key, its JSON value).
class Table {
 public:
  Table() { w_.begin_array(json::Writer::Layout::kLines); }
  void add(const std::vector<std::pair<std::string, std::string>>& fields) {
    w_.begin_object(json::Writer::Layout::kInline);
    for (const auto& [key, value] : fields) w_.key(key).raw(value);
    w_.end_object();
  }
  /// The table's text so far (the array closed on a copy).
  std::string text() const {
    json::Writer w = w_;
    return w.end_array().str();
  }

 private:
  json::Writer w_;
};

std::string scene_name(int scene) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "scene-%04d", scene + 1);
  return buf;
}

std::string log_name(const SynthOptions& opt, int scene) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "synth-s%llu-%04d", (unsigned long long)opt.seed, scene + 1);
  return buf;
}

std::string sensor_filename(const SynthOptions& opt, int scene, const std::string& channel, int64_t ts, const char* ext) {
  return "samples/" + channel + "/" + log_name(opt, scene) + "__" + channel + "__" + std::to_string(ts) + ext;
}

}  // namespace

std::string semantic_map_filename(const std::string& image_filename) {
  const size_t dot = image_filename.rfind('.');
  const size_t slash = image_filename.rfind('/');
  const std::string stem = (dot == std::string::npos || (slash != std::string::npos && dot < slash))
                               ? image_filename : image_filename.substr(0, dot);
  return "semantic/" + stem + ".npz";
}

int64_t key_frame_timestamp(int scene, int k) {
  return 1533000000000000LL + int64_t(scene) * 1000000000LL + int64_t(k) * 500000LL;
}

std::string make_token(uint64_t seed, const std::string& kind, int64_t a, int64_t b, int64_t c) {
  uint64_t h = hash_combine(hash_combine(hash_combine(hash_combine(seed, fnv64(kind)), uint64_t(a)), uint64_t(b)), uint64_t(c));
  uint64_t h2 = splitmix64(h ^ 0x5bd1e995ULL);
  char buf[33];
  std::snprintf(buf, sizeof(buf), "%016llx%016llx", (unsigned long long)h, (unsigned long long)h2);
  return buf;
}

Pose ego_pose_at(const World& world, double t) {
  Pose2 p = world.ego.pose_at(t);
  Pose e;
  e.R = rot_z(p.yaw);
  e.t = {p.x, p.y, 0.0};
  return e;
}

World scene_world(const SynthOptions& opt, int scene) {
  WorldOptions wo;
  wo.seed = opt.seed;
  wo.scene_index = scene;
  wo.duration_s = kKeyFrameDt * std::max(1, opt.samples_per_scene - 1);
  return make_world(wo);
}

SampleRender render_sample(const World& world, int k, const SynthOptions& opt) {
  SampleRender out;
  const double t = kKeyFrameDt * k;
  out.ego2world = ego_pose_at(world, t);
  const double half = 130.0;
  std::vector<Primitive> all = world.primitives_at(t), near;
  near.reserve(all.size());
  const Vec3& e = out.ego2world.t;
  for (const Primitive& p : all)
    if (p.xmax > e.x - half && p.xmin < e.x + half && p.ymax > e.y - half && p.ymin < e.y + half) near.push_back(p);
  SceneIndex index(std::move(near), e.x, e.y, half, 3.0);
  std::vector<uint32_t> stamp;
  uint32_t ray_id = 0;
  out.cams = make_camera_rig(opt.width, opt.height);
  for (size_t c = 0; c < out.cams.size(); ++c)
    out.images.push_back(render_camera(index, world, out.cams[c], out.ego2world,
                                       hash_combine(world.seed, uint64_t(k) * 16 + c), &stamp, &ray_id));
  out.lidar = lidar_scan(index, world, out.ego2world, opt.lidar_azimuth_steps, &stamp, &ray_id);
  out.gt = voxelize(index, world, out.ego2world, &out.owner);
  camera_visibility(out.cams, out.images, &out.gt);
  lidar_visibility(out.lidar, &out.gt);

  // annotations: objects within 60 m with a lidar return or a camera-visible part
  std::vector<int> lidar_count(world.objects.size(), 0);
  for (const LidarPoint& lp : out.lidar)
    if (lp.object >= 0) ++lidar_count[size_t(lp.object)];
  Pose world2ego = out.ego2world.inverse();
  for (int i = 0; i < int(world.objects.size()); ++i) {
    const Object& o = world.objects[size_t(i)];
    Pose2 p = world.object_pose(i, t);
    Vec3 c_ego = world2ego.apply({p.x, p.y, 0.5 * o.h});
    if (std::hypot(c_ego.x, c_ego.y) > 60.0) continue;
    int seen = 0;
    double cy = std::cos(p.yaw), sy = std::sin(p.yaw);
    for (int a = -1; a <= 1; ++a)
      for (int b = -1; b <= 1; ++b)
        for (int h = 0; h < 3; ++h) {
          double lx = 0.4 * a * o.l, ly = 0.4 * b * o.w, z = (0.15 + 0.35 * h) * o.h;
          Vec3 q = world2ego.apply({p.x + cy * lx - sy * ly, p.y + sy * lx + cy * ly, z});
          for (size_t cidx = 0; cidx < out.cams.size(); ++cidx) {
            double u, v, depth;
            const Camera& cam = out.cams[cidx];
            if (!cam.project(q, &u, &v, &depth)) continue;
            if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) continue;
            double dist = (cam.sensor2ego.inverse().apply(q)).norm();
            if (dist < out.images[cidx].dist[size_t(int(v)) * cam.width + size_t(int(u))] + 0.3) {
              ++seen;
              break;
            }
          }
        }
    if (lidar_count[size_t(i)] == 0 && seen == 0) continue;
    out.annotations.push_back({i, lidar_count[size_t(i)], seen / 27.0});
  }
  return out;
}

std::vector<uint8_t> sample_picture(const SampleRender& s, int* width, int* height) {
  const int W = s.images[0].width, H = s.images[0].height;
  const int bev = 400;
  *width = 3 * W;
  *height = 2 * H + bev + 8;
  std::vector<uint8_t> pic(size_t(*width) * *height * 3, 16);
  const int layout[2][3] = {{2, 0, 1}, {4, 3, 5}};  // FRONT_LEFT FRONT FRONT_RIGHT / BACK_LEFT BACK BACK_RIGHT
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) {
      const CameraImage& img = s.images[size_t(layout[r][c])];
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
          for (int ch = 0; ch < 3; ++ch)
            pic[(size_t(r * H + y) * *width + size_t(c * W + x)) * 3 + ch] = img.rgb[(size_t(y) * W + x) * 3 + ch];
    }
  const int x0 = (*width - bev) / 2, y0 = 2 * H + 8;
  for (int r = 0; r < bev; ++r)
    for (int c = 0; c < bev; ++c) {
      int i = occ::kGridX - 1 - r * occ::kGridX / bev,
          j = occ::kGridY - 1 - c * occ::kGridY / bev;  // x forward = up, y left = left
      Vec3 col(0, 0, 0);
      for (int k = occ::kGridZ - 1; k >= 0; --k) {
        int cls = s.gt.semantics[occ_index(i, j, k)];
        if (cls != occ::kFree) {
          col = class_albedo()[size_t(cls)] * (0.6 + 0.4 * k / (occ::kGridZ - 1.0));
          break;
        }
      }
      if (std::abs(i - 100) <= 5 && std::abs(j - 100) <= 2) col = Vec3(1, 1, 1);  // ego
      size_t o = (size_t(y0 + r) * *width + size_t(x0 + c)) * 3;
      pic[o] = uint8_t(std::lround(std::min(1.0, col.x) * 255));
      pic[o + 1] = uint8_t(std::lround(std::min(1.0, col.y) * 255));
      pic[o + 2] = uint8_t(std::lround(std::min(1.0, col.z) * 255));
    }
  return pic;
}

namespace {

// The top-level folders of a synthetic world besides its table folder (`sweeps/` is never written, but a world
// next to real-data conventions may have one): what --overwrite removes, with the table folder and .demo_* stamps.
constexpr const char* kWorldFolders[] = {"samples", "sweeps", "gts", "semantic", "splits"};

bool is_world_folder(const std::string& name) {
  return std::any_of(std::begin(kWorldFolders), std::end(kWorldFolders), [&](const char* f) { return name == f; });
}

std::string read_head(const fs::path& p, size_t max_bytes) {
  std::ifstream f(p, std::ios::binary);
  std::string s(max_bytes, '\0');
  f.read(s.data(), std::streamsize(max_bytes));
  s.resize(size_t(std::max<std::streamsize>(0, f.gcount())));
  return s;
}

// `out` as an absolute path without a trailing separator; a symbolic link to a folder stands for its target (the
// world is staged next to the target, on its file system).
fs::path output_path(const std::string& out) {
  if (out.empty()) SW_THROW(ConfigError, "synth: --out must not be empty");
  fs::path p = fs::absolute(fs::path(out)).lexically_normal();
  if (!p.has_filename()) p = p.parent_path();  // "data/synth/" -> "data/synth"
  std::error_code ec;
  if (fs::is_symlink(p, ec)) {
    fs::path target = fs::canonical(p, ec);
    if (ec) SW_THROW(ConfigError, "synth: --out ", out, " is a symbolic link to nothing: ", ec.message());
    p = target;
  }
  if (!p.has_filename() || p == p.root_path()) SW_THROW(ConfigError, "synth: --out ", out, " must name a folder");
  return p;
}

// Throws ConfigError unless `out` may receive a new world: absent, an empty folder, or with `overwrite` a folder
// that holds nothing but a synthetic world (so that --overwrite can never delete anything else, e.g. a real
// nuScenes folder or a file the user keeps there). Returns true when `out` holds a world to replace.
bool check_output_folder(const fs::path& out, const std::string& given, bool overwrite) {
  std::error_code ec;
  const fs::file_status st = fs::status(out, ec);
  if (!fs::exists(st)) return false;
  if (!fs::is_directory(st)) SW_THROW(ConfigError, "synth: --out ", given, " exists and is not a folder");
  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(out)) entries.push_back(e.path());
  if (entries.empty()) return false;
  std::sort(entries.begin(), entries.end());
  if (!overwrite) {
    std::string names;
    for (size_t i = 0; i < std::min<size_t>(3, entries.size()); ++i)
      names += (i ? ", " : "") + entries[i].filename().string();
    if (entries.size() > 3) names += ", ...";
    SW_THROW(ConfigError, "synth: --out ", given, " is not empty (", names,
             "); pass --overwrite to replace the synthetic world in it, or choose another folder");
  }
  for (const fs::path& e : entries) {
    const std::string name = e.filename().string();
    const bool dir = fs::is_directory(e, ec);
    if (dir && is_world_folder(name)) continue;
    if (name.rfind(".demo_", 0) == 0 && fs::is_regular_file(e, ec)) continue;
    const fs::path log = e / "log.json";
    if (dir && fs::is_regular_file(log, ec)) {  // a table folder: replaced only if synth wrote it
      if (read_head(log, size_t(1) << 20).find("\"vehicle\": \"synth\"") != std::string::npos) continue;
      SW_THROW(ConfigError, "synth: --overwrite replaces only a world written by sparseworld synth, and ",
               log.string(), " has no \"vehicle\": \"synth\" record; nothing was changed in ", given);
    }
    SW_THROW(ConfigError, "synth: --overwrite: ", e.string(),
             " is not part of a synthetic world (its table folder, samples/, sweeps/, gts/, semantic/, splits/, "
             ".demo_* stamps); nothing was changed: move it out of ",
             given, " or choose another --out");
  }
  return true;
}

// A new empty folder next to `out` named <out's name><infix><random>, on the same file system (renames stay
// within it); created with mkdir so that the umask applies as it would to `out` itself.
fs::path make_sibling_folder(const fs::path& out, const char* infix) {
  std::error_code ec;
  fs::create_directories(out.parent_path(), ec);
  if (ec) SW_THROW(DataError, "synth: cannot create ", out.parent_path().string(), ": ", ec.message());
  std::random_device rd;
  for (int attempt = 0; attempt < 100; ++attempt) {
    char suffix[16];
    std::snprintf(suffix, sizeof(suffix), "%06x", unsigned(rd()) & 0xffffffu);
    const fs::path p = out.parent_path() / (out.filename().string() + infix + suffix);
    if (::mkdir(p.c_str(), 0777) == 0) return p;
    if (errno != EEXIST) SW_THROW(DataError, "synth: cannot create ", p.string(), ": ", std::strerror(errno));
  }
  SW_THROW(DataError, "synth: cannot find a free name for a folder next to ", out.string());
}

// Swaps two paths in one step (Linux renameat2 RENAME_EXCHANGE). False where the kernel or file system cannot.
bool exchange_paths(const fs::path& a, const fs::path& b) {
#if defined(__linux__) && defined(SYS_renameat2)
  constexpr unsigned kRenameExchange = 1u << 1;  // RENAME_EXCHANGE of <linux/fs.h>
  if (::syscall(SYS_renameat2, AT_FDCWD, a.c_str(), AT_FDCWD, b.c_str(), kRenameExchange) == 0) return true;
  if (errno != EINVAL && errno != ENOSYS && errno != ENOTSUP && errno != EOPNOTSUPP)
    SW_THROW(DataError, "synth: cannot swap ", a.string(), " and ", b.string(), ": ", std::strerror(errno));
#endif
  return false;
}

void remove_or_warn(const fs::path& p) {
  std::error_code ec;
  fs::remove_all(p, ec);
  if (ec) spdlog::warn("synth: could not remove {}: {} (safe to delete)", p.string(), ec.message());
}

// Puts the finished world `staged` at `out` so that `out` holds the old world or the new one, never a mix or a
// half, then deletes the old one. On an exception `staged` still holds the new world and `out` the old one.
void install_world(const fs::path& staged, const fs::path& out, bool replace) {
  std::error_code ec;
  if (!replace) {  // absent or an empty folder, which rename(2) replaces
    fs::rename(staged, out, ec);
    if (ec) SW_THROW(DataError, "synth: cannot move ", staged.string(), " to ", out.string(), ": ", ec.message());
    return;
  }
  if (exchange_paths(staged, out)) {
    remove_or_warn(staged);  // now the old world
    return;
  }
  // No atomic swap here: the old world steps aside first (an interruption in between leaves it at <out>.old-*).
  const fs::path old = make_sibling_folder(out, ".old-");
  fs::rename(out, old, ec);
  if (ec) {
    remove_or_warn(old);
    SW_THROW(DataError, "synth: cannot move ", out.string(), " aside: ", ec.message());
  }
  fs::rename(staged, out, ec);
  if (ec) {
    std::error_code back;
    fs::rename(old, out, back);
    SW_THROW(DataError, "synth: cannot move ", staged.string(), " to ", out.string(), ": ", ec.message(),
             back ? " (the old world is at " + old.string() + ")" : std::string());
  }
  remove_or_warn(old);
}

void check_options(const SynthOptions& opt) {
  if (opt.scenes < 1 || opt.scenes > 9999) SW_THROW(ConfigError, "synth: --scenes must be in [1, 9999], got ", opt.scenes);
  if (opt.samples_per_scene < 1)
    SW_THROW(ConfigError, "synth: --samples-per-scene must be >= 1, got ", opt.samples_per_scene);
  if (opt.width < 16 || opt.height < 16 || opt.width > 4096 || opt.height > 4096)
    SW_THROW(ConfigError, "synth: --image-size must be within 16x16 .. 4096x4096, got ", opt.width, "x", opt.height);
  if (opt.jpeg_quality < 1 || opt.jpeg_quality > 100)
    SW_THROW(ConfigError, "synth: --jpeg-quality must be in [1, 100], got ", opt.jpeg_quality);
  const std::string& v = opt.version;
  if (v.empty() || v == "." || v == ".." || v.find('/') != std::string::npos || is_world_folder(v) ||
      v.rfind(".demo_", 0) == 0)
    SW_THROW(ConfigError, "synth: --version-name must be one folder name other than ", "samples, sweeps, gts, ",
             "semantic and splits, got '", v, "'");
}

/// fn(i) for i in [0, n) on up to `threads` threads; the first exception stops the others' next tasks and is
/// rethrown here.
void parallel_for(int n, int threads, const std::function<void(int)>& fn) {
  std::atomic<int> next{0};
  std::vector<std::thread> pool;
  std::mutex err_mu;
  std::exception_ptr err;
  for (int w = 0; w < std::min(threads, n); ++w)
    pool.emplace_back([&] {
      for (int task; (task = next++) < n;) {
        try {
          fn(task);
        } catch (...) {
          std::lock_guard<std::mutex> lock(err_mu);
          if (!err) err = std::current_exception();
          next = n;
        }
      }
    });
  for (auto& th : pool) th.join();
  if (err) std::rethrow_exception(err);
}

const std::vector<std::string>& channels() {
  static const std::vector<std::string> c = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK",
                                             "CAM_BACK_LEFT", "CAM_BACK_RIGHT", kLidar};
  return c;
}

/// The sensor files of key frame k of scene s: the camera JPEGs, the semantic maps, the LiDAR sweep; then releases
/// the pixels that the observed GT does not need (rgb, depth_dm, cls).
void write_sensor_files(const SynthOptions& opt, int s, int k, SampleRender& r) {
  const int64_t ts = key_frame_timestamp(s, k);
  const fs::path out(opt.out);
  for (size_t c = 0; c < r.cams.size(); ++c)
    write_file_bytes((out / sensor_filename(opt, s, r.cams[c].channel, ts, ".jpg")).string(),
                jpeg_bytes(r.images[c].rgb, r.images[c].width, r.images[c].height, opt.jpeg_quality));
  if (opt.semantic_maps)
    for (size_t c = 0; c < r.cams.size(); ++c) {
      const CameraImage& im = r.images[c];
      const std::vector<int64_t> hw = {int64_t(im.height), int64_t(im.width)};
      write_file_bytes((out / semantic_map_filename(sensor_filename(opt, s, r.cams[c].channel, ts, ".jpg"))).string(),
                       npz_bytes({{"semantics", hw, &im.cls}, {"depth", hw, nullptr, &im.depth_dm}}));
    }
  if (opt.lidar_files) {
    Pose e2l = lidar_to_ego().inverse();
    std::string bin;
    bin.reserve(r.lidar.size() * 20);
    for (const LidarPoint& lp : r.lidar) {
      Vec3 q = e2l.apply(lp.p_ego);
      float v[5] = {float(q.x), float(q.y), float(q.z), lp.intensity, float(lp.ring)};
      bin.append(reinterpret_cast<const char*>(v), sizeof(v));
    }
    write_file_bytes((out / sensor_filename(opt, s, kLidar, ts, ".pcd.bin")).string(), bin);
  }
  for (CameraImage& im : r.images) {
    std::vector<uint8_t>().swap(im.rgb);
    std::vector<uint16_t>().swap(im.depth_dm);
    std::vector<uint8_t>().swap(im.cls);
  }
}

/// gts/<scene>/<sample token>/labels.npz of key frame k of scene s.
void write_gt_file(const SynthOptions& opt, int s, int k, const SampleRender& r) {
  const fs::path out(opt.out);
  std::vector<int64_t> shape = {occ::kGridX, occ::kGridY, occ::kGridZ};
  write_file_bytes((out / "gts" / scene_name(s) / make_token(opt.seed, "sample", s, k) / "labels.npz").string(),
              npz_bytes({{"semantics", shape, &r.gt.semantics},
                         {"mask_lidar", shape, &r.gt.mask_lidar},
                         {"mask_camera", shape, &r.gt.mask_camera}}));
}

/// The nuScenes v1.0 tables of the world, filled scene by scene, then written into <out>/<version>/.
class WorldTables {
 public:
  explicit WorldTables(const SynthOptions& opt) : opt_(opt), seed_(opt.seed), N_(opt.samples_per_scene) {}
  void add_static();
  void add_scene(int s, const World& w, const Pose* poses);
  void add_instances(int s, const World& w, const std::vector<SampleRender::Annotation>* anns);
  void write() const;

 private:
  std::string sample_token(int s, int k) const { return make_token(seed_, "sample", s, k); }
  std::string sd_token(int s, int k, int ch) const { return make_token(seed_, "sample_data", s, k, ch); }
  const SynthOptions& opt_;
  uint64_t seed_;
  int N_;
  Table t_sensor_, t_cs_, t_log_, t_scene_, t_sample_, t_sd_, t_ego_, t_inst_, t_ann_, t_cat_, t_vis_;
};

void WorldTables::add_static() {
  const auto& ch_names = channels();
  for (size_t ch = 0; ch < ch_names.size(); ++ch)
    t_sensor_.add({{"token", str_json(make_token(0, "sensor", int64_t(ch)))},
                   {"channel", str_json(ch_names[ch])},
                   {"modality", str_json(ch < 6 ? "camera" : "lidar")}});
  const char* cat_names[] = {"human.pedestrian.adult", "movable_object.barrier", "movable_object.trafficcone",
                             "vehicle.bicycle", "vehicle.bus.rigid", "vehicle.car", "vehicle.construction",
                             "vehicle.motorcycle", "vehicle.trailer", "vehicle.truck"};
  const int cat_index[] = {2, 9, 12, 14, 16, 17, 18, 21, 22, 23};  // nuScenes-lidarseg indices
  for (int c = 0; c < 10; ++c)
    t_cat_.add({{"token", str_json(make_token(0, std::string("category:") + cat_names[c]))},
                {"name", str_json(cat_names[c])},
                {"description", str_json("synthetic")},
                {"index", std::to_string(cat_index[c])}});
  const char* vis_level[] = {"v0-40", "v40-60", "v60-80", "v80-100"};
  for (int v = 0; v < 4; ++v)
    t_vis_.add({{"description", str_json(std::string("visibility of whole object is between ") + vis_level[v])},
                {"token", str_json(std::to_string(v + 1))},
                {"level", str_json(vis_level[v])}});
}

void WorldTables::add_scene(int s, const World& w, const Pose* poses) {
  const auto& ch_names = channels();
  const std::vector<Camera> rig = make_camera_rig(opt_.width, opt_.height);
  std::string scene_tok = make_token(seed_, "scene", s), log_tok = make_token(seed_, "log", s);
  t_log_.add({{"token", str_json(log_tok)},
              {"logfile", str_json(log_name(opt_, s))},
              {"vehicle", str_json("synth")},
              {"date_captured", str_json("2018-08-01")},
              {"location", str_json("synth-city")}});
  char desc[160];
  std::snprintf(desc, sizeof(desc), "synthetic world: seed %llu, %d lane(s) per direction, blocks %.0f x %.0f m",
                (unsigned long long)seed_, w.roads.lanes, w.roads.bx, w.roads.by);
  t_scene_.add({{"token", str_json(scene_tok)},
                {"log_token", str_json(log_tok)},
                {"nbr_samples", std::to_string(N_)},
                {"first_sample_token", str_json(sample_token(s, 0))},
                {"last_sample_token", str_json(sample_token(s, N_ - 1))},
                {"name", str_json(scene_name(s))},
                {"description", str_json(desc)}});
  for (size_t ch = 0; ch < ch_names.size(); ++ch) {
    Pose p = ch < 6 ? rig[ch].sensor2ego : lidar_to_ego();
    std::string K = "[]";
    if (ch < 6) {
      const Camera& c = rig[ch];
      K = "[" + vec_json({c.fx, 0, c.cx}) + ", " + vec_json({0, c.fy, c.cy}) + ", " + vec_json({0, 0, 1}) + "]";
    }
    t_cs_.add({{"token", str_json(make_token(seed_, "calibrated_sensor", s, int64_t(ch)))},
               {"sensor_token", str_json(make_token(0, "sensor", int64_t(ch)))},
               {"translation", vec_json({p.t.x, p.t.y, p.t.z})},
               {"rotation", quat_json(p.R)},
               {"camera_intrinsic", K}});
  }
  for (int k = 0; k < N_; ++k) {
    int64_t ts = key_frame_timestamp(s, k);
    t_sample_.add({{"token", str_json(sample_token(s, k))},
                   {"timestamp", std::to_string(ts)},
                   {"prev", str_json(k > 0 ? sample_token(s, k - 1) : "")},
                   {"next", str_json(k + 1 < N_ ? sample_token(s, k + 1) : "")},
                   {"scene_token", str_json(scene_tok)}});
    const Pose& ep = poses[k];
    for (size_t ch = 0; ch < ch_names.size(); ++ch) {
      std::string tok = sd_token(s, k, int(ch));
      bool cam = ch < 6;
      t_sd_.add({{"token", str_json(tok)},
                 {"sample_token", str_json(sample_token(s, k))},
                 {"ego_pose_token", str_json(tok)},
                 {"calibrated_sensor_token", str_json(make_token(seed_, "calibrated_sensor", s, int64_t(ch)))},
                 {"timestamp", std::to_string(ts)},
                 {"fileformat", str_json(cam ? "jpg" : "pcd")},
                 {"is_key_frame", "true"},
                 {"height", std::to_string(cam ? opt_.height : 0)},
                 {"width", std::to_string(cam ? opt_.width : 0)},
                 {"filename", str_json(sensor_filename(opt_, s, ch_names[ch], ts, cam ? ".jpg" : ".pcd.bin"))},
                 {"prev", str_json(k > 0 ? sd_token(s, k - 1, int(ch)) : "")},
                 {"next", str_json(k + 1 < N_ ? sd_token(s, k + 1, int(ch)) : "")}});
      t_ego_.add({{"token", str_json(tok)},
                  {"timestamp", std::to_string(ts)},
                  {"rotation", quat_json(ep.R)},
                  {"translation", vec_json({ep.t.x, ep.t.y, ep.t.z})}});
    }
  }
}

void WorldTables::add_instances(int s, const World& w, const std::vector<SampleRender::Annotation>* anns) {
  // instances and their annotation chains
  std::vector<std::vector<std::pair<int, SampleRender::Annotation>>> per_obj(w.objects.size());
  for (int k = 0; k < N_; ++k)
    for (const auto& a : anns[k]) per_obj[size_t(a.object)].push_back({k, a});
  for (size_t i = 0; i < w.objects.size(); ++i) {
    const auto& list = per_obj[i];
    if (list.empty()) continue;
    const Object& o = w.objects[i];
    std::string inst = make_token(seed_, "instance", s, int64_t(i));
    auto ann_tok = [&](size_t n) { return make_token(seed_, "sample_annotation", s, int64_t(i), list[n].first); };
    t_inst_.add({{"token", str_json(inst)},
                 {"category_token", str_json(make_token(0, "category:" + o.category))},
                 {"nbr_annotations", std::to_string(list.size())},
                 {"first_annotation_token", str_json(ann_tok(0))},
                 {"last_annotation_token", str_json(ann_tok(list.size() - 1))}});
    for (size_t n = 0; n < list.size(); ++n) {
      int k = list[n].first;
      Pose2 p = w.object_pose(int(i), kKeyFrameDt * k);
      double vf = list[n].second.visible_fraction;
      int vis = vf < 0.4 ? 1 : (vf < 0.6 ? 2 : (vf < 0.8 ? 3 : 4));
      t_ann_.add({{"token", str_json(ann_tok(n))},
                  {"sample_token", str_json(sample_token(s, k))},
                  {"instance_token", str_json(inst)},
                  {"visibility_token", str_json(std::to_string(vis))},
                  {"attribute_tokens", "[]"},
                  {"translation", vec_json({p.x, p.y, 0.5 * o.h})},
                  {"size", vec_json({o.w, o.l, o.h})},
                  {"rotation", quat_json(rot_z(p.yaw))},
                  {"prev", str_json(n > 0 ? ann_tok(n - 1) : "")},
                  {"next", str_json(n + 1 < list.size() ? ann_tok(n + 1) : "")},
                  {"num_lidar_pts", std::to_string(list[n].second.num_lidar_pts)},
                  {"num_radar_pts", "0"}});
    }
  }
}

void WorldTables::write() const {
  fs::path dir = fs::path(opt_.out) / opt_.version;
  const std::pair<const char*, const Table*> tables[] = {
      {"sensor", &t_sensor_},   {"calibrated_sensor", &t_cs_}, {"log", &t_log_},
      {"scene", &t_scene_},     {"sample", &t_sample_},        {"sample_data", &t_sd_},
      {"ego_pose", &t_ego_},    {"instance", &t_inst_},        {"sample_annotation", &t_ann_},
      {"category", &t_cat_},    {"visibility", &t_vis_}};
  for (const auto& [name, table] : tables) write_file_bytes((dir / (std::string(name) + ".json")).string(), table->text());
  write_file_bytes((dir / "attribute.json").string(), "[]\n");
  write_file_bytes((dir / "map.json").string(), "[]\n");
}

/// splits/<name>.txt, one scene name a line (the loader's resolve_split format)
void write_splits(const SynthOptions& opt) {
  const int S = opt.scenes;
  int nval = opt.val_scenes >= 0 ? std::min(opt.val_scenes, S) : (S == 1 ? 0 : (S + 3) / 4);
  std::string train = "# synthetic train scenes (sparseworld synth --seed " + std::to_string(opt.seed) + ")\n";
  std::string val = "# synthetic val scenes (sparseworld synth --seed " + std::to_string(opt.seed) + ")\n";
  for (int s = 0; s < S; ++s) (s < S - nval ? train : val) += scene_name(s) + "\n";
  write_file_bytes((fs::path(opt.out) / "splits" / "train.txt").string(), train);
  write_file_bytes((fs::path(opt.out) / "splits" / "val.txt").string(), val);
}

// Writes the whole world into opt.out (an empty folder).
SynthStats write_world(const SynthOptions& opt) {
  auto t0 = std::chrono::steady_clock::now();
  const int S = opt.scenes, N = opt.samples_per_scene;
  int threads = opt.threads > 0 ? opt.threads : int(std::max(1u, std::thread::hardware_concurrency()));

  // worlds (in parallel over scenes), then every key frame (in parallel over samples)
  std::vector<World> worlds(static_cast<size_t>(S));
  parallel_for(S, threads, [&](int s) { worlds[size_t(s)] = scene_world(opt, s); });
  std::vector<std::vector<SampleRender::Annotation>> anns(size_t(S) * N);
  std::vector<Pose> poses(size_t(S) * N);
  int done = 0;
  const int total = S * N;
  for (int s = 0; s < S; ++s) {
    // images, semantic maps and lidar as each frame is rendered; the complete GT at once too (and the frame
    // released but for its pose and annotations), the observed GT once the scene's observations are complete
    std::vector<SampleRender> frames = render_scene(worlds[size_t(s)], opt, threads, [&](int k, SampleRender& r) {
      write_sensor_files(opt, s, k, r);
      if (opt.observed_gt) return;
      write_gt_file(opt, s, k, r);
      SampleRender kept;
      kept.ego2world = r.ego2world;
      kept.annotations = std::move(r.annotations);
      r = std::move(kept);
    });
    if (opt.observed_gt) parallel_for(N, threads, [&](int k) { write_gt_file(opt, s, k, frames[size_t(k)]); });
    for (int k = 0; k < N; ++k) {
      anns[size_t(s) * N + k] = std::move(frames[size_t(k)].annotations);
      poses[size_t(s) * N + k] = frames[size_t(k)].ego2world;
      ++done;
      if (opt.on_progress) opt.on_progress(done, total);
      if (done % 20 == 0 || done == total) spdlog::info("synth: {}/{} key frames", done, total);
    }
  }

  WorldTables tables(opt);
  tables.add_static();
  for (int s = 0; s < S; ++s) {
    tables.add_scene(s, worlds[size_t(s)], &poses[size_t(s) * N]);
    tables.add_instances(s, worlds[size_t(s)], &anns[size_t(s) * N]);
  }
  tables.write();
  write_splits(opt);
  SynthStats st;
  st.samples = S * N;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace

std::vector<SampleRender> render_scene(const World& world, const SynthOptions& opt, int threads,
                                       const std::function<void(int k, SampleRender& r)>& on_rendered) {
  const int N = opt.samples_per_scene;
  std::vector<SampleRender> frames(static_cast<size_t>(N));
  std::vector<SceneObservations> seen(opt.observed_gt ? size_t(N) : 0);
  parallel_for(N, threads, [&](int k) {
    SampleRender& r = frames[size_t(k)];
    r = render_sample(world, k, opt);
    if (opt.observed_gt) seen[size_t(k)] = observe(world, kKeyFrameDt * k, r.ego2world, r.cams, r.images, r.lidar);
    if (on_rendered) on_rendered(k, r);
  });
  if (!opt.observed_gt) return frames;
  // pairwise union into seen[0]: log2(N) rounds of merges
  for (int step = 1; step < N; step *= 2)
    parallel_for((N + 2 * step - 1) / (2 * step), threads, [&](int m) {
      const size_t a = size_t(m) * 2 * step, b = a + size_t(step);
      if (b < size_t(N)) seen[a].merge(seen[b]), seen[b] = {};
    });
  const SceneObservations& all = seen[0];
  parallel_for(N, threads, [&](int k) {
    SampleRender& r = frames[size_t(k)];
    keep_observed(world, kKeyFrameDt * k, r.ego2world, all, r.owner, &r.gt);
    std::fill(r.gt.mask_camera.begin(), r.gt.mask_camera.end(), uint8_t(0));
    camera_visibility(r.cams, r.images, &r.gt);
  });
  return frames;
}

SynthStats generate(const SynthOptions& opt) {
  check_options(opt);
  const fs::path out = output_path(opt.out);
  const bool replace = check_output_folder(out, opt.out, opt.overwrite);
  // Written in a sibling folder and moved into place when complete: an interrupted or failed run leaves <out> as
  // it was (and at worst a <out>.tmp-* folder, safe to delete).
  const fs::path staged = make_sibling_folder(out, ".tmp-");
  try {
    SynthOptions o = opt;
    o.out = staged.string();
    SynthStats st = write_world(o);
    install_world(staged, out, replace);
    return st;
  } catch (...) {
    remove_or_warn(staged);
    throw;
  }
}

}  // namespace sw::synth
