// Tests of the synthetic nuScenes/Occ3D generator (src/synth, docs/synth.md).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <set>
#include <variant>

#include "core/error.h"
#include "synth/synth_generator.h"
#include "io/files.h"
#include "io/jpeg.h"
#include "io/png.h"
#include "synth/synth_io.h"
#include "test_util.h"

namespace sw::synth {
namespace {

namespace fs = std::filesystem;
using sw::test::TempDir;

/// A JPEG file decoded to RGB (io/jpeg.h).
std::vector<uint8_t> read_rgb_jpeg(const std::string& path, int* w, int* h) {
  JpegRows r = decode_jpeg(read_file_bytes(path), path);
  *w = r.width;
  *h = r.height;
  return std::move(r.data);
}

// ---- a minimal JSON reader (objects, arrays, strings without escapes other than \" and \\, numbers, literals) ----
struct Json {
  enum Kind { kNull, kBool, kNum, kStr, kArr, kObj } kind = kNull;
  bool b = false;
  double num = 0;
  std::string str;
  std::vector<Json> arr;
  std::map<std::string, Json> obj;
  const Json& operator[](const std::string& k) const {
    auto it = obj.find(k);
    if (it == obj.end()) throw std::runtime_error("missing key " + k);
    return it->second;
  }
  bool has(const std::string& k) const { return obj.count(k) > 0; }
};

struct JsonParser {
  const std::string& s;
  size_t i = 0;
  void ws() {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  }
  void expect(char c) {
    ws();
    if (i >= s.size() || s[i] != c) throw std::runtime_error(std::string("expected ") + c + " at " + std::to_string(i));
    ++i;
  }
  std::string string() {
    expect('"');
    std::string out;
    while (i < s.size() && s[i] != '"') {
      if (s[i] == '\\') ++i;
      out.push_back(s[i++]);
    }
    expect('"');
    return out;
  }
  Json value() {
    ws();
    Json j;
    char c = s.at(i);
    if (c == '{') {
      j.kind = Json::kObj;
      ++i;
      ws();
      if (s[i] == '}') return ++i, j;
      for (;;) {
        std::string k = string();
        expect(':');
        j.obj[k] = value();
        ws();
        if (s[i] == ',') { ++i; continue; }
        expect('}');
        return j;
      }
    }
    if (c == '[') {
      j.kind = Json::kArr;
      ++i;
      ws();
      if (s[i] == ']') return ++i, j;
      for (;;) {
        j.arr.push_back(value());
        ws();
        if (s[i] == ',') { ++i; continue; }
        expect(']');
        return j;
      }
    }
    if (c == '"') {
      j.kind = Json::kStr;
      j.str = string();
      return j;
    }
    if (s.compare(i, 4, "true") == 0) return i += 4, j.kind = Json::kBool, j.b = true, j;
    if (s.compare(i, 5, "false") == 0) return i += 5, j.kind = Json::kBool, j;
    if (s.compare(i, 4, "null") == 0) return i += 4, j;
    size_t end = i;
    while (end < s.size() && std::string("+-0123456789.eE").find(s[end]) != std::string::npos) ++end;
    if (end == i) throw std::runtime_error("bad JSON at " + std::to_string(i));
    j.kind = Json::kNum;
    j.num = std::stod(s.substr(i, end - i));
    i = end;
    return j;
  }
};

Json parse_json_file(const std::string& path) {
  std::string text = sw::test::read_file(path);
  JsonParser p{text};
  Json j = p.value();
  p.ws();
  EXPECT_EQ(p.i, text.size()) << "trailing bytes in " << path;
  return j;
}

/// /usr/bin/python3 (SW_PYTHON) when it has numpy, else "" (the numpy checks then skip).
std::string python_numpy() {
  static const std::string py = [] {
    std::string p = SW_PYTHON;
    return !p.empty() && sw::test::run(p + " -c 'import numpy'").code == 0 ? p : std::string();
  }();
  return py;
}

bool is_token(const std::string& t) {
  if (t.size() != 32) return false;
  for (char c : t)
    if (!std::isxdigit(static_cast<unsigned char>(c)) || std::isupper(static_cast<unsigned char>(c))) return false;
  return true;
}

std::map<std::string, Json> by_token(const Json& table) {
  std::map<std::string, Json> m;
  for (const Json& r : table.arr) m[r["token"].str] = r;
  return m;
}

SynthOptions tiny(const std::string& out, uint64_t seed) {
  SynthOptions o;
  o.out = out;
  o.scenes = 1;
  o.samples_per_scene = 3;
  o.width = 64;
  o.height = 36;
  o.seed = seed;
  o.threads = 2;
  o.lidar_azimuth_steps = 256;
  return o;
}

std::vector<std::string> files_under(const fs::path& root) {
  std::vector<std::string> out;
  for (auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), root).string());
  std::sort(out.begin(), out.end());
  return out;
}

// A tiny dataset shared by the table / npz tests.
class SynthTiny : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    generate(tiny(dir_->path.string(), 7));
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string table(const std::string& name) { return (*dir_) / ("v1.0-synth/" + name + ".json"); }
  static TempDir* dir_;
};
TempDir* SynthTiny::dir_ = nullptr;

// ---- formats ----------------------------------------------------------------------------------------------------

TEST(SynthIo, NpyHeaderIsNumpyV1Aligned) {
  std::vector<uint8_t> data(2 * 3 * 4, 5);
  std::string b = npy_bytes({2, 3, 4}, data);
  ASSERT_EQ(b.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  size_t hlen = uint8_t(b[8]) | (size_t(uint8_t(b[9])) << 8);
  EXPECT_EQ((10 + hlen) % 64, 0u);
  EXPECT_EQ(b.size(), 10 + hlen + data.size());
  std::string header = b.substr(10, hlen);
  EXPECT_EQ(header.rfind("{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3, 4), }", 0), 0u) << header;
  EXPECT_EQ(header.back(), '\n');
  EXPECT_NE(npy_bytes({5}, std::vector<uint8_t>(5)).find("'shape': (5,)"), std::string::npos);
  EXPECT_THROW(npy_bytes({2, 2}, data), sw::Error);
}

TEST(SynthIo, NpzLoadsInNumpy) {
  std::string py = python_numpy();
  if (py.empty()) GTEST_SKIP() << "no /usr/bin/python3 with numpy";
  TempDir tmp;
  std::vector<uint8_t> a(200 * 200 * 16), m(200 * 200 * 16);
  for (size_t k = 0; k < a.size(); ++k) a[k] = uint8_t((k * 7) % 18), m[k] = uint8_t(k % 3 == 0);
  std::vector<int64_t> shape = {200, 200, 16};
  write_file_bytes(tmp / "labels.npz", npz_bytes({{"semantics", shape, &a}, {"mask_lidar", shape, &m}, {"mask_camera", shape, &m}}));
  auto r = sw::test::run(py + " -c \"import numpy as np; d=np.load('" + (tmp / "labels.npz") +
                         "'); s=d['semantics']; c=d['mask_camera']; "
                         "print(sorted(d.files), s.shape, s.dtype, c.dtype, int(s[3,4,5]), int(s.sum()), int(c.sum()))\"");
  ASSERT_EQ(r.code, 0) << r.output;
  size_t idx = (3 * 200 + 4) * 16 + 5;
  uint64_t sum = 0, msum = 0;
  for (size_t k = 0; k < a.size(); ++k) sum += a[k], msum += m[k];
  EXPECT_EQ(r.output, "['mask_camera', 'mask_lidar', 'semantics'] (200, 200, 16) uint8 uint8 " +
                          std::to_string(a[idx]) + " " + std::to_string(sum) + " " + std::to_string(msum) + "\n");
}

TEST(SynthIo, JpegAndPngRoundTrip) {
  TempDir tmp;
  int W = 40, H = 24;
  std::vector<uint8_t> rgb(size_t(W) * H * 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) rgb[(size_t(y) * W + x) * 3] = uint8_t(x * 6), rgb[(size_t(y) * W + x) * 3 + 1] = 128,
                                rgb[(size_t(y) * W + x) * 3 + 2] = uint8_t(y * 10);
  write_file_bytes(tmp / "a.jpg", jpeg_bytes(rgb, W, H, 95));
  int w = 0, h = 0;
  auto back = read_rgb_jpeg(tmp / "a.jpg", &w, &h);
  ASSERT_EQ(w, W);
  ASSERT_EQ(h, H);
  double err = 0;
  for (size_t k = 0; k < rgb.size(); ++k) err += std::abs(int(back[k]) - int(rgb[k]));
  EXPECT_LT(err / rgb.size(), 3.0);
  std::string png = encode_png(rgb.data(), W, H);
  EXPECT_EQ(png.substr(1, 3), "PNG");
}

// ---- geometry ---------------------------------------------------------------------------------------------------

TEST(SynthGeometry, CameraRigMatchesNuScenesConventions) {
  auto cams = make_camera_rig(352, 198);
  ASSERT_EQ(cams.size(), 6u);
  const char* names[6] = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT"};
  for (int c = 0; c < 6; ++c) EXPECT_EQ(cams[size_t(c)].channel, names[c]);
  // the real CAM_FRONT rotation is ~[0.5, -0.5, 0.5, -0.5] (w, x, y, z)
  auto q = mat_to_quat(cams[0].sensor2ego.R);
  EXPECT_NEAR(q[0], 0.5, 1e-9);
  EXPECT_NEAR(q[1], -0.5, 1e-9);
  EXPECT_NEAR(q[2], 0.5, 1e-9);
  EXPECT_NEAR(q[3], -0.5, 1e-9);
  // 70 degrees horizontal FOV: fx = 176 / tan(35 deg)
  EXPECT_NEAR(cams[0].fx, 176.0 / std::tan(35.0 * M_PI / 180), 1e-9);
  EXPECT_NEAR(cams[3].fx, 176.0 / std::tan(55.0 * M_PI / 180), 1e-9);
  // a point 10 m ahead projects to the front image centre column; one left-ahead into FRONT_LEFT
  double u, v, d;
  ASSERT_TRUE(cams[0].project({11.7, 0, 1.51}, &u, &v, &d));
  EXPECT_NEAR(u, 176.0, 1e-9);
  EXPECT_NEAR(v, 99.0, 1e-9);
  EXPECT_NEAR(d, 10.0, 1e-9);
  EXPECT_FALSE(cams[0].project({-5, 0, 1.5}, &u, &v, &d));
  ASSERT_TRUE(cams[2].project({3, 10, 1.5}, &u, &v, &d));  // 26 degrees left of the FRONT_LEFT axis
  EXPECT_NEAR(u, 176.0 - 176.0 * std::tan(std::atan2(9.51, 1.45) - 55.0 * M_PI / 180) / std::tan(35.0 * M_PI / 180), 1e-6);
  // lidar: x right, y forward => lidar2ego maps lidar +y to ego +x
  Vec3 f = lidar_to_ego().R * Vec3(0, 1, 0);
  EXPECT_NEAR(f.x, 1.0, 1e-12);
  auto ql = mat_to_quat(lidar_to_ego().R);
  EXPECT_NEAR(ql[0], std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(ql[3], -std::sqrt(0.5), 1e-12);
}

TEST(SynthGeometry, PrimitiveHitsAndContainment) {
  Primitive b;
  b.shape = Shape::kBox;
  b.c = {10, 0, 1};
  b.hx = 2, b.hy = 1, b.hz = 1;
  b.cos_yaw = std::cos(M_PI / 2), b.sin_yaw = std::sin(M_PI / 2);  // long axis along y
  b.finalize();
  EXPECT_NEAR(b.xmin, 9, 1e-12);
  EXPECT_NEAR(b.ymax, 2, 1e-12);
  Vec3 n;
  double t = b.intersect({0, 0, 1}, {1, 0, 0}, 0, 100, &n);
  EXPECT_NEAR(t, 9.0, 1e-12);
  EXPECT_NEAR(n.x, -1.0, 1e-12);
  EXPECT_TRUE(b.contains({10, 1.9, 1.5}));
  EXPECT_FALSE(b.contains({11.1, 0, 1}));
  Primitive c;
  c.shape = Shape::kCylinder;
  c.c = {0, 5, 1};
  c.hx = 0.5, c.hz = 1;
  c.finalize();
  EXPECT_NEAR(c.intersect({0, 0, 1}, {0, 1, 0}, 0, 100, &n), 4.5, 1e-12);
  EXPECT_NEAR(c.intersect({0, 5, 10}, {0, 0, -1}, 0, 100, &n), 8.0, 1e-12);  // top cap
  EXPECT_NEAR(n.z, 1.0, 1e-12);
}

// ---- dataset ----------------------------------------------------------------------------------------------------

TEST(SynthDataset, DeterministicBySeed) {
  TempDir a, b, c;
  generate(tiny(a.path.string(), 3));
  SynthOptions ob = tiny(b.path.string(), 3);
  ob.threads = 1;  // the thread count must not matter
  generate(ob);
  generate(tiny(c.path.string(), 4));
  auto fa = files_under(a.path), fb = files_under(b.path);
  ASSERT_EQ(fa, fb);
  ASSERT_GT(fa.size(), 3u * 6 + 3 + 10);
  for (const auto& f : fa) EXPECT_EQ(sw::test::read_file(a / f), sw::test::read_file(b / f)) << f;
  // another seed gives other tokens, poses and GT
  EXPECT_NE(sw::test::read_file(a / "v1.0-synth/sample.json"), sw::test::read_file(c / "v1.0-synth/sample.json"));
  EXPECT_NE(sw::test::read_file(a / "v1.0-synth/ego_pose.json"), sw::test::read_file(c / "v1.0-synth/ego_pose.json"));
  auto npz = [](const fs::path& root) {
    for (auto& e : fs::recursive_directory_iterator(root / "gts"))
      if (e.path().filename() == "labels.npz") return sw::test::read_file(e.path().string());
    return std::string();
  };
  EXPECT_NE(npz(a.path), npz(c.path));
}

TEST_F(SynthTiny, TablesAreLinkedNuScenes) {
  Json scene = parse_json_file(table("scene")), sample = parse_json_file(table("sample")),
       sd = parse_json_file(table("sample_data")), cs = parse_json_file(table("calibrated_sensor")),
       sensor = parse_json_file(table("sensor")), ego = parse_json_file(table("ego_pose")),
       inst = parse_json_file(table("instance")), ann = parse_json_file(table("sample_annotation")),
       cat = parse_json_file(table("category")), log = parse_json_file(table("log"));
  ASSERT_EQ(scene.arr.size(), 1u);
  const Json& sc = scene.arr[0];
  EXPECT_EQ(sc["name"].str, "scene-0001");
  EXPECT_EQ(sc["nbr_samples"].num, 3);
  EXPECT_TRUE(by_token(log).count(sc["log_token"].str));
  auto samples = by_token(sample), sds = by_token(sd), css = by_token(cs), sensors = by_token(sensor),
       egos = by_token(ego), insts = by_token(inst), anns = by_token(ann), cats = by_token(cat);
  // the sample linked list
  std::vector<std::string> chain;
  std::string tok = sc["first_sample_token"].str, prev;
  while (!tok.empty()) {
    ASSERT_TRUE(samples.count(tok)) << tok;
    const Json& s = samples[tok];
    EXPECT_EQ(s["prev"].str, prev);
    EXPECT_EQ(s["scene_token"].str, sc["token"].str);
    chain.push_back(tok);
    prev = tok;
    tok = s["next"].str;
  }
  ASSERT_EQ(chain.size(), 3u);
  EXPECT_EQ(chain.back(), sc["last_sample_token"].str);
  EXPECT_EQ(samples[chain[1]]["timestamp"].num - samples[chain[0]]["timestamp"].num, 500000);
  // 7 key-frame sample_data per sample, one per channel, each with an ego pose and a calibrated sensor
  std::map<std::string, std::set<std::string>> channels;
  for (const Json& r : sd.arr) {
    EXPECT_TRUE(is_token(r["token"].str));
    EXPECT_TRUE(r["is_key_frame"].b);
    ASSERT_TRUE(egos.count(r["ego_pose_token"].str));
    ASSERT_TRUE(css.count(r["calibrated_sensor_token"].str));
    const Json& c = css[r["calibrated_sensor_token"].str];
    std::string ch = sensors[c["sensor_token"].str]["channel"].str;
    channels[r["sample_token"].str].insert(ch);
    EXPECT_EQ(egos[r["ego_pose_token"].str]["timestamp"].num, r["timestamp"].num);
    if (ch.rfind("CAM_", 0) == 0) {
      EXPECT_EQ(r["width"].num, 64);
      EXPECT_EQ(r["height"].num, 36);
      EXPECT_EQ(r["filename"].str.rfind("samples/" + ch + "/", 0), 0u) << r["filename"].str;
      EXPECT_TRUE(fs::exists((*dir_) / r["filename"].str)) << r["filename"].str;
      ASSERT_EQ(c["camera_intrinsic"].arr.size(), 3u);
      EXPECT_EQ(c["camera_intrinsic"].arr[2].arr[2].num, 1.0);
    } else {
      EXPECT_EQ(ch, "LIDAR_TOP");
      EXPECT_EQ(c["rotation"].arr.size(), 4u);
      EXPECT_NEAR(c["translation"].arr[2].num, 1.84019, 1e-9);
    }
    if (!r["prev"].str.empty()) EXPECT_EQ(sds[r["prev"].str]["next"].str, r["token"].str);
  }
  ASSERT_EQ(channels.size(), 3u);
  for (auto& kv : channels) EXPECT_EQ(kv.second.size(), 7u);
  for (const auto& t : chain) EXPECT_TRUE(fs::exists((*dir_) / ("gts/scene-0001/" + t + "/labels.npz")));
  // annotations: instance chains, categories, boxes
  ASSERT_GT(ann.arr.size(), 0u);
  for (const Json& in : inst.arr) {
    ASSERT_TRUE(cats.count(in["category_token"].str));
    std::string a = in["first_annotation_token"].str;
    int n = 0;
    std::string last;
    while (!a.empty()) {
      ASSERT_TRUE(anns.count(a));
      EXPECT_EQ(anns[a]["instance_token"].str, in["token"].str);
      EXPECT_TRUE(samples.count(anns[a]["sample_token"].str));
      EXPECT_EQ(anns[a]["size"].arr.size(), 3u);
      last = a;
      a = anns[a]["next"].str;
      ++n;
    }
    EXPECT_EQ(n, in["nbr_annotations"].num);
    EXPECT_EQ(last, in["last_annotation_token"].str);
  }
  std::set<std::string> names;
  for (const Json& c : cat.arr) names.insert(c["name"].str);
  for (const char* n : {"vehicle.car", "human.pedestrian.adult", "movable_object.barrier", "movable_object.trafficcone",
                        "vehicle.truck", "vehicle.bus.rigid", "vehicle.bicycle", "vehicle.motorcycle"})
    EXPECT_TRUE(names.count(n)) << n;
}

TEST_F(SynthTiny, NpzMatchesInMemoryGtAndNumpy) {
  Json sample = parse_json_file(table("sample"));
  Json scene = parse_json_file(table("scene"));
  std::string tok = scene.arr[0]["first_sample_token"].str;
  std::string path = (*dir_) / ("gts/scene-0001/" + tok + "/labels.npz");
  SynthOptions opt = tiny(dir_->path.string(), 7);
  World w = scene_world(opt, 0);
  SampleRender r = std::move(render_scene(w, opt, 1)[0]);  // as generate() writes it (the complete GT)
  std::vector<int64_t> shape = {200, 200, 16};
  EXPECT_EQ(sw::test::read_file(path), npz_bytes({{"semantics", shape, &r.gt.semantics},
                                                  {"mask_lidar", shape, &r.gt.mask_lidar},
                                                  {"mask_camera", shape, &r.gt.mask_camera}}));
  std::string py = python_numpy();
  if (py.empty()) GTEST_SKIP() << "no /usr/bin/python3 with numpy";
  auto res = sw::test::run(py + " -c \"import numpy as np; d=np.load('" + path +
                           "'); s=d['semantics']; print(s.shape, s.dtype, d['mask_lidar'].dtype, "
                           "' '.join(str(int(v)) for v in np.bincount(s.ravel(), minlength=18)), "
                           "int(d['mask_camera'].sum()), int(d['mask_lidar'].sum()))\"");
  ASSERT_EQ(res.code, 0) << res.output;
  std::vector<int> count(18, 0);
  int cam = 0, lid = 0;
  for (size_t k = 0; k < r.gt.semantics.size(); ++k) ++count[r.gt.semantics[k]], cam += r.gt.mask_camera[k], lid += r.gt.mask_lidar[k];
  std::string expect = "(200, 200, 16) uint8 uint8";
  for (int c = 0; c < 18; ++c) expect += (c ? " " : " ") + std::to_string(count[size_t(c)]);
  expect += " " + std::to_string(cam) + " " + std::to_string(lid) + "\n";
  EXPECT_EQ(res.output, expect);
}

Pose pose_of(const Json& rec) {
  Pose p;
  const auto& q = rec["rotation"].arr;
  p.R = quat_to_mat({q[0].num, q[1].num, q[2].num, q[3].num});
  const auto& t = rec["translation"].arr;
  p.t = {t[0].num, t[1].num, t[2].num};
  return p;
}

TEST_F(SynthTiny, TableCalibrationReproducesTheRendererProjection) {
  // occ2img = K4 . inv(ego2global_C . sensor2ego_C) . ego2global_L (docs/data-eval.md §1.3), from the JSON alone
  Json sd = parse_json_file(table("sample_data")), cs = parse_json_file(table("calibrated_sensor")),
       sensor = parse_json_file(table("sensor")), ego = parse_json_file(table("ego_pose")),
       scene = parse_json_file(table("scene"));
  auto css = by_token(cs), sensors = by_token(sensor), egos = by_token(ego);
  std::string first = scene.arr[0]["first_sample_token"].str;
  SynthOptions opt = tiny(dir_->path.string(), 7);
  World w = scene_world(opt, 0);
  SampleRender r = render_sample(w, 0, opt);
  Pose ego2global_L;
  std::map<std::string, const Json*> cams;
  for (const Json& rec : sd.arr) {
    if (rec["sample_token"].str != first) continue;
    std::string ch = sensors[css[rec["calibrated_sensor_token"].str]["sensor_token"].str]["channel"].str;
    if (ch == "LIDAR_TOP") ego2global_L = pose_of(egos[rec["ego_pose_token"].str]);
    else cams[ch] = &rec;
  }
  ASSERT_EQ(cams.size(), 6u);
  int checked = 0;
  for (const Camera& cam : r.cams) {
    const Json& rec = *cams.at(cam.channel);
    const Json& c = css[rec["calibrated_sensor_token"].str];
    Pose ego2cam = (pose_of(egos[rec["ego_pose_token"].str]) * pose_of(c)).inverse() * ego2global_L;
    const auto& K = c["camera_intrinsic"].arr;
    for (double x = -30; x <= 30; x += 7.5)
      for (double y = -30; y <= 30; y += 7.5) {
        Vec3 p(x, y, 0.7);
        Vec3 q = ego2cam.apply(p);
        double u0, v0, d0;
        bool in = cam.project(p, &u0, &v0, &d0);
        EXPECT_EQ(in, q.z > 0.1);
        if (!in) continue;
        double u = (K[0].arr[0].num * q.x + K[0].arr[1].num * q.y + K[0].arr[2].num * q.z) / q.z;
        double v = (K[1].arr[0].num * q.x + K[1].arr[1].num * q.y + K[1].arr[2].num * q.z) / q.z;
        EXPECT_NEAR(u, u0, 1e-6);
        EXPECT_NEAR(v, v0, 1e-6);
        ++checked;
      }
  }
  EXPECT_GT(checked, 100);
  // the LIDAR_TOP ego pose is the renderer's ego pose
  EXPECT_NEAR(ego2global_L.t.x, r.ego2world.t.x, 1e-9);
  EXPECT_NEAR(ego2global_L.R(1, 0), r.ego2world.R(1, 0), 1e-12);
}

TEST(SynthGt, ContainsExpectedClassesAndPlausibleMasks) {
  SynthOptions opt = tiny("", 11);
  std::vector<int> count(18, 0);
  int64_t cam = 0, lid = 0, n = 0;
  for (int s = 0; s < 2; ++s) {
    World w = scene_world(opt, s);
    SampleRender r = render_sample(w, 0, opt);
    for (size_t k = 0; k < r.gt.semantics.size(); ++k) {
      ++count[r.gt.semantics[k]];
      cam += r.gt.mask_camera[k];
      lid += r.gt.mask_lidar[k];
      ++n;
    }
    // ground layer: every column has exactly one non-free voxel at k = 2 unless an object covers it
    int ground = 0;
    for (int i = 0; i < occ::kGridX; ++i)
      for (int j = 0; j < occ::kGridY; ++j) ground += r.gt.semantics[occ_index(i, j, 2)] != occ::kFree;
    EXPECT_EQ(ground, occ::kGridX * occ::kGridY);
    for (int i = 0; i < occ::kGridX; i += 7)
      for (int j = 0; j < occ::kGridY; j += 7) EXPECT_EQ(r.gt.semantics[occ_index(i, j, 0)], occ::kFree);
    // the ego stands on the road, and most ground voxels 5..20 m ahead are seen by the cameras
    EXPECT_EQ(r.gt.semantics[occ_index(100, 100, 2)], 11);
    int ahead = 0, seen = 0;
    for (int i = 113; i < 150; ++i)
      for (int j = 95; j < 105; ++j) ++ahead, seen += r.gt.mask_camera[occ_index(i, j, 2)];
    EXPECT_GT(seen, ahead / 2);
  }
  for (int c : {4, 11, 13, 15, 16}) EXPECT_GT(count[size_t(c)], 0) << "class " << c;
  EXPECT_GT(count[14] + count[12], 0);
  EXPECT_GT(count[7] + count[1] + count[8] + count[10] + count[3] + count[2] + count[6], 0);
  EXPECT_GT(count[17], n * 8 / 10);  // mostly free, like Occ3D
  EXPECT_GT(double(cam) / n, 0.05);
  EXPECT_LT(double(cam) / n, 0.9);
  EXPECT_GT(double(lid) / n, 0.01);
  EXPECT_LT(double(lid) / n, double(cam) / n);
}

TEST(SynthGt, ObservationCellsHoldTheirPoints) {
  for (const Vec3& p : {Vec3(0.01, -0.01, 0.0), Vec3(-1234.56, 987.65, -2.35), Vec3(40.049, -39.951, 5.399)}) {
    const Vec3 c = observation_cell_centre(observation_cell(p));
    EXPECT_LE(std::abs(c.x - p.x), 0.05 + 1e-9) << p.x;
    EXPECT_LE(std::abs(c.y - p.y), 0.05 + 1e-9) << p.y;
    EXPECT_LE(std::abs(c.z - p.z), 0.05 + 1e-9) << p.z;
    EXPECT_EQ(observation_cell(c), observation_cell(p));
    EXPECT_NE(observation_cell(p + Vec3(0.1, 0, 0)), observation_cell(p));
    EXPECT_NE(observation_cell(p + Vec3(0, -0.1, 0)), observation_cell(p));
    EXPECT_NE(observation_cell(p + Vec3(0, 0, 0.1)), observation_cell(p));
  }
  SceneObservations a, b;
  a.world = {1, 5, 9};
  b.world = {2, 5};
  b.objects = {{}, {7, 3}};
  a.merge(b);
  EXPECT_EQ(a.world, (std::vector<uint64_t>{1, 2, 5, 9}));
  ASSERT_EQ(a.objects.size(), 2u);
  EXPECT_EQ(a.objects[1], (std::vector<uint64_t>{3, 7}));
}

// The observed GT (`--gt observed`; docs/synth.md "Occ3D GT"): the complete GT less what no sensor saw.
TEST(SynthGt, ObservedGtIsTheCompleteGtWhereTheSensorsSawASurface) {
  SynthOptions opt = tiny("", 11);
  opt.observed_gt = true;
  opt.width = 176;
  opt.height = 99;
  opt.samples_per_scene = 4;
  opt.lidar_azimuth_steps = 512;
  World w = scene_world(opt, 0);
  std::vector<SampleRender> seen = render_scene(w, opt, 2);
  SynthOptions one = opt;
  one.samples_per_scene = 1;
  const SampleRender first_only = std::move(render_scene(w, one, 1)[0]);
  SynthOptions complete = opt;
  complete.observed_gt = false;
  ASSERT_EQ(seen.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    const SampleRender full = render_sample(w, k, opt);
    const SampleRender& r = seen[size_t(k)];
    int64_t kept = 0, occupied = 0, interior = 0, interior_kept = 0, hits = 0, hits_kept = 0;
    for (int i = 0; i < occ::kGridX; ++i)
      for (int j = 0; j < occ::kGridY; ++j)
        for (int z = 0; z < occ::kGridZ; ++z) {
          const size_t idx = occ_index(i, j, z);
          const uint8_t c = full.gt.semantics[idx], o = r.gt.semantics[idx];
          ASSERT_TRUE(o == occ::kFree || o == c) << "a voxel the primitives do not fill, or another class";
          if (c == occ::kFree) continue;
          ++occupied, kept += o != occ::kFree;
          bool inner = i > 0 && j > 0 && z > 0 && i + 1 < occ::kGridX && j + 1 < occ::kGridY && z + 1 < occ::kGridZ;
          for (int a = 0; a < 3 && inner; ++a)
            for (int sgn : {-1, 1}) {
              const int di = a == 0 ? sgn : 0, dj = a == 1 ? sgn : 0, dz = a == 2 ? sgn : 0;
              inner = inner && full.gt.semantics[occ_index(i + di, j + dj, z + dz)] != occ::kFree;
            }
          interior += inner, interior_kept += inner && o != occ::kFree;
        }
    // what a camera pixel of this frame hit within 30 m, 0.2 m beyond the surface, is in the GT where the
    // primitive that was hit fills that voxel (up to the 0.1 m cells the observations are kept in)
    for (size_t c = 0; c < r.cams.size(); ++c) {
      const Camera& cam = r.cams[c];
      const CameraImage& img = full.images[c];
      for (int v = 0; v < cam.height; v += 3)
        for (int u = 0; u < cam.width; u += 3) {
          const size_t pix = size_t(v) * cam.width + u;
          if (!(img.dist[pix] < 30)) continue;
          const Vec3 d = (cam.sensor2ego.R * Vec3((u + 0.5 - cam.cx) / cam.fx, (v + 0.5 - cam.cy) / cam.fy, 1.0))
                             .normalized();
          const Vec3 q = cam.sensor2ego.t + d * (img.dist[pix] + 0.2);
          const int i = int(std::floor((q.x + 40) / 0.4)), j = int(std::floor((q.y + 40) / 0.4)),
                    z = int(std::floor((q.z + 1) / 0.4));
          if (i < 0 || j < 0 || z < 0 || i >= occ::kGridX || j >= occ::kGridY || z >= occ::kGridZ) continue;
          const size_t idx = occ_index(i, j, z);
          if (full.gt.semantics[idx] == occ::kFree || full.owner[idx] != img.object[pix]) continue;
          ++hits, hits_kept += r.gt.semantics[idx] != occ::kFree;
        }
    }
    EXPECT_GT(hits, 500) << "frame " << k;
    EXPECT_GE(double(hits_kept), 0.95 * double(hits)) << "frame " << k;
    EXPECT_GT(interior, 1000) << "frame " << k;  // solid cars and tree crowns in the complete GT
    // (the point 0.2 m inside a surface may fall in an interior voxel where the surface is near a voxel face)
    EXPECT_LT(double(interior_kept), 0.05 * double(interior)) << "frame " << k;
    EXPECT_LT(double(kept), 0.8 * double(occupied)) << "frame " << k;
    EXPECT_GT(double(kept), 0.2 * double(occupied)) << "frame " << k;
    // the ground under the ego and the road just ahead are seen
    EXPECT_EQ(r.gt.semantics[occ_index(110, 100, 2)], 11) << "frame " << k;
    // masks: mask_lidar as in the complete GT, mask_camera recomputed on the observed semantics
    EXPECT_EQ(r.gt.mask_lidar, full.gt.mask_lidar);
    OccupancyGT again = r.gt;
    std::fill(again.mask_camera.begin(), again.mask_camera.end(), uint8_t(0));
    camera_visibility(r.cams, full.images, &again);
    EXPECT_EQ(again.mask_camera, r.gt.mask_camera);
  }
  // observations accumulate over the scene: frame 0 with four frames' observations keeps all it keeps with its own
  int64_t own = 0, more = 0;
  for (size_t idx = 0; idx < first_only.gt.semantics.size(); ++idx) {
    const bool a = first_only.gt.semantics[idx] != occ::kFree, b = seen[0].gt.semantics[idx] != occ::kFree;
    ASSERT_TRUE(!a || b) << "voxel " << idx;
    own += a, more += b;
  }
  EXPECT_GT(more, own);
  // the result does not depend on the number of threads
  std::vector<SampleRender> again = render_scene(w, opt, 3);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(again[size_t(k)].gt.semantics, seen[size_t(k)].gt.semantics) << k;
  // with observed_gt off (the default), generate() writes the complete GT of render_sample()
  std::vector<SampleRender> all = render_scene(w, complete, 2);
  EXPECT_EQ(all[1].gt.semantics, render_sample(w, 1, complete).gt.semantics);
}

TEST(SynthWorld, EgoDrivesWithStopsTurnsAndSpeedsUpTo15) {
  SynthOptions opt;
  opt.samples_per_scene = 40;
  int stops = 0, turns = 0;
  double vmax = 0;
  for (uint64_t seed = 1; seed <= 4; ++seed)
    for (int s = 0; s < 4; ++s) {
      opt.seed = seed;
      World w = scene_world(opt, s);
      bool stopped = false;
      double yaw0 = w.ego.pose_at(0).yaw, max_turn = 0;
      for (int k = 0; k + 1 < 40; ++k) {
        Pose2 a = w.ego.pose_at(0.5 * k), b = w.ego.pose_at(0.5 * (k + 1));
        double v = std::hypot(b.x - a.x, b.y - a.y) / 0.5;
        vmax = std::max(vmax, v);
        stopped |= v < 0.05;
        max_turn = std::max(max_turn, std::abs(std::remainder(b.yaw - yaw0, 2 * M_PI)));
        // the ego stays on the driveable surface
        EXPECT_EQ(w.roads.ground_class(b.x, b.y, w.seed), 11) << "seed " << seed << " scene " << s << " k " << k;
      }
      stops += stopped;
      turns += max_turn > 1.2;
    }
  EXPECT_LE(vmax, 15.0 + 1e-6);
  EXPECT_GT(vmax, 10.0);
  EXPECT_GT(stops, 0);
  EXPECT_GT(turns, 0);
  EXPECT_LT(stops, 16);
}

/// World-frame centroid of the GT voxels of class `cls` within `radius` of (x, y).
bool class_centroid(const SampleRender& r, int cls, double x, double y, double radius, double* cx, double* cy, int* n) {
  double sx = 0, sy = 0;
  *n = 0;
  for (int i = 0; i < occ::kGridX; ++i)
    for (int j = 0; j < occ::kGridY; ++j)
      for (int k = 0; k < occ::kGridZ; ++k) {
        if (r.gt.semantics[occ_index(i, j, k)] != cls) continue;
        Vec3 p = r.ego2world.apply(voxel_centre(i, j, k));
        if (std::hypot(p.x - x, p.y - y) > radius) continue;
        sx += p.x, sy += p.y, ++*n;
      }
  if (*n == 0) return false;
  *cx = sx / *n, *cy = sy / *n;
  return true;
}

TEST(SynthGt, MovingCarVoxelsShiftWithTheCar) {
  // find an isolated moving car close to the ego in some small world
  for (uint64_t seed = 1; seed < 12; ++seed) {
    SynthOptions opt = tiny("", seed);
    World w = scene_world(opt, 0);
    for (int i = 0; i < int(w.objects.size()); ++i) {
      const Object& o = w.objects[size_t(i)];
      if (o.cls != 4 || o.motion.kind == Motion::kStatic) continue;
      Pose2 p0 = w.object_pose(i, 0), p1 = w.object_pose(i, 0.5);
      Pose2 e0 = w.ego.pose_at(0), e1 = w.ego.pose_at(0.5);
      double shift = std::hypot(p1.x - p0.x, p1.y - p0.y);
      if (shift < 1.5 || std::hypot(p0.x - e0.x, p0.y - e0.y) > 25 || std::hypot(p1.x - e1.x, p1.y - e1.y) > 25) continue;
      bool isolated = true;
      for (int j = 0; j < int(w.objects.size()) && isolated; ++j) {
        if (j == i || w.objects[size_t(j)].cls != 4) continue;
        for (double t : {0.0, 0.5}) {
          Pose2 q = w.object_pose(j, t), pi = w.object_pose(i, t);
          if (std::hypot(q.x - pi.x, q.y - pi.y) < 9) isolated = false;
        }
      }
      if (!isolated) continue;
      SampleRender r0 = render_sample(w, 0, opt), r1 = render_sample(w, 1, opt);
      double rad = 0.5 * o.l + 1.0;
      double x0, y0, x1, y1;
      int n0, n1;
      ASSERT_TRUE(class_centroid(r0, 4, p0.x, p0.y, rad, &x0, &y0, &n0));
      ASSERT_TRUE(class_centroid(r1, 4, p1.x, p1.y, rad, &x1, &y1, &n1));
      EXPECT_GT(n0, 20);
      EXPECT_GT(n1, 20);
      // the voxels move with the car (to within a voxel), in the world frame
      EXPECT_NEAR(x1 - x0, p1.x - p0.x, 0.4);
      EXPECT_NEAR(y1 - y0, p1.y - p0.y, 0.4);
      // and the old footprint no longer holds (most of) the car
      int stale;
      double sx, sy;
      class_centroid(r1, 4, p0.x, p0.y, std::max(0.3, std::min(rad, shift - 0.5 * o.l)), &sx, &sy, &stale);
      EXPECT_LT(stale, n0);
      return;
    }
  }
  FAIL() << "no isolated moving car near the ego in seeds 1..11";
}

// ---- rendering: GT voxels projected with the camera model land on pixels of their class's colour --------------

/// Class whose albedo best explains colour c up to a brightness factor (shading/texture only scale the albedo).
double round_trip_match(const SampleRender& r, const std::vector<std::vector<uint8_t>>& images, int cls,
                        double cam_yaw_error, int* tested) {
  int match = 0;
  *tested = 0;
  for (size_t c = 0; c < r.cams.size(); ++c) {
    Camera cam = r.cams[c];
    cam.sensor2ego.R = rot_z(cam_yaw_error) * cam.sensor2ego.R;
    Pose ego2cam = cam.sensor2ego.inverse();
    for (int i = 0; i < occ::kGridX; ++i)
      for (int j = 0; j < occ::kGridY; ++j)
        for (int k = 0; k < occ::kGridZ; ++k) {
          size_t idx = occ_index(i, j, k);
          if (r.gt.semantics[idx] != cls || !r.gt.mask_camera[idx]) continue;
          Vec3 q = ego2cam.apply(voxel_centre(i, j, k));  // inv(cam2ego) . p
          if (q.z < 1.0 || q.norm() > 40) continue;
          double u = cam.fx * q.x / q.z + cam.cx, v = cam.fy * q.y / q.z + cam.cy;  // K . q
          if (u < 1 || v < 1 || u >= cam.width - 1 || v >= cam.height - 1) continue;
          // only voxels whose centre is the visible surface at that pixel (unoccluded)
          const CameraImage& img = r.images[c];
          size_t pix = size_t(int(v)) * cam.width + size_t(int(u));
          if (cam_yaw_error == 0 && std::abs(q.norm() - img.dist[pix]) > 0.5) continue;
          const uint8_t* p = &images[c][pix * 3];
          ++*tested;
          int got = nearest_albedo_class(Vec3(p[0], p[1], p[2]) * (1.0 / 255.0));
          match += got == cls;
          if (std::getenv("SW_SYNTH_DEBUG") && cam_yaw_error == 0 && got != cls)
            std::printf("cls %d got %d rgb %d %d %d true-cls %d dist %.1f\n", cls, got, p[0], p[1], p[2], img.cls[pix], q.norm());
        }
  }
  return *tested ? double(match) / *tested : 0.0;
}

TEST(SynthRender, GtVoxelsProjectOntoPixelsOfTheirClass) {
  TempDir dir;
  SynthOptions opt;
  opt.out = dir.path.string();
  opt.scenes = 1;
  opt.samples_per_scene = 1;
  opt.seed = 5;
  opt.threads = 2;
  opt.lidar_azimuth_steps = 256;
  generate(opt);
  World w = scene_world(opt, 0);
  SampleRender r = render_sample(w, 0, opt);
  // the JPEGs on disk, in camera order
  Json sd = parse_json_file(dir / "v1.0-synth/sample_data.json");
  std::vector<std::vector<uint8_t>> images;
  for (size_t c = 0; c < r.cams.size(); ++c) {
    std::string want = "samples/" + r.cams[c].channel + "/";
    for (const Json& rec : sd.arr)
      if (rec["filename"].str.rfind(want, 0) == 0) {
        int W, H;
        images.push_back(read_rgb_jpeg(dir / rec["filename"].str, &W, &H));
        ASSERT_EQ(W, 352);
        ASSERT_EQ(H, 198);
      }
  }
  ASSERT_EQ(images.size(), 6u);
  for (int cls : {4, 11, 15, 16}) {
    int tested = 0;
    double f = round_trip_match(r, images, cls, 0.0, &tested);
    EXPECT_GT(tested, 30) << "class " << cls;
    EXPECT_GT(f, 0.7) << "class " << cls << " (" << tested << " voxels)";
    // a camera model rotated by 20 degrees must not pass
    int tested_bad = 0;
    double fb = round_trip_match(r, images, cls, 20.0 * M_PI / 180, &tested_bad);
    if (cls != 11) EXPECT_LT(fb, f - 0.2) << "class " << cls;
    std::printf("round trip class %d: %d voxels, %.3f match (camera rotated 20 deg: %.3f)\n", cls, tested, f, fb);
  }
  // the docs picture can be made from it
  int pw, ph;
  auto pic = sample_picture(r, &pw, &ph);
  EXPECT_EQ(pic.size(), size_t(pw) * ph * 3);
  if (const char* out = std::getenv("SW_SYNTH_PICTURE")) write_file_bytes(out, encode_png(pic.data(), pw, ph));
}

// ---- the output folder ------------------------------------------------------------------------------------------

/// The names in `folder` (to see that no staging folder is left next to a world).
std::vector<std::string> names_in(const fs::path& folder) {
  std::vector<std::string> out;
  for (auto& e : fs::directory_iterator(folder)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

/// The gts/<scene>/<sample_token> folders of a world.
std::set<std::string> gt_folders(const fs::path& world) {
  std::set<std::string> out;
  for (auto& scene : fs::directory_iterator(world / "gts"))
    for (auto& sample : fs::directory_iterator(scene.path())) out.insert(fs::relative(sample.path(), world).string());
  return out;
}

struct StopRun {};  // thrown by on_progress below: not a sw::Error, so nothing else can be mistaken for it

TEST(SynthOutput, ANonEmptyFolderIsRefusedWithoutOverwrite) {
  TempDir parent;
  const fs::path out = parent.path / "world";
  generate(tiny(out.string(), 1));
  sw::test::write_file((out / ".demo_1x3").string(), "");
  const auto files = files_under(out);
  const std::string samples = sw::test::read_file((out / "v1.0-synth/sample.json").string());
  const std::string err = sw::test::error_of<ConfigError>([&] { generate(tiny(out.string(), 2)); }, "no error");
  EXPECT_NE(err.find(out.string()), std::string::npos) << err;
  EXPECT_NE(err.find("not empty"), std::string::npos) << err;
  EXPECT_NE(err.find("pass --overwrite"), std::string::npos) << err;
  EXPECT_EQ(files_under(out), files);
  EXPECT_EQ(sw::test::read_file((out / "v1.0-synth/sample.json").string()), samples);
  EXPECT_EQ(names_in(parent.path), std::vector<std::string>{"world"});
}

TEST(SynthOutput, OverwriteReplacesTheOldWorldCompletely) {
  TempDir parent, fresh;
  const fs::path out = parent.path / "world";
  SynthOptions old = tiny(out.string(), 1);
  old.scenes = 2;
  old.lidar_files = true;
  generate(old);
  sw::test::write_file((out / ".demo_2x3").string(), "");
  sw::test::write_file((out / "sweeps/CAM_FRONT/old.jpg").string(), "old");
  sw::test::write_file((out / "v1.0-synth/sw_index.bin").string(), "old index cache");
  const std::set<std::string> old_gts = gt_folders(out);
  ASSERT_TRUE(fs::exists(out / "gts/scene-0002"));
  SynthOptions now = tiny(out.string(), 2);
  now.overwrite = true;
  generate(now);
  // exactly what the same options write into an empty folder: nothing of the old world is left
  const fs::path ref = fresh.path / "world";
  generate(tiny(ref.string(), 2));
  const auto files = files_under(out);
  ASSERT_EQ(files, files_under(ref));
  for (const auto& f : files)
    EXPECT_EQ(sw::test::read_file((out / f).string()), sw::test::read_file((ref / f).string())) << f;
  for (const char* gone : {"gts/scene-0002", "samples/LIDAR_TOP", "sweeps", ".demo_2x3", "v1.0-synth/sw_index.bin"})
    EXPECT_FALSE(fs::exists(out / gone)) << gone;
  for (const auto& g : old_gts) EXPECT_FALSE(fs::exists(out / g)) << g;
  EXPECT_EQ(names_in(parent.path), std::vector<std::string>{"world"});  // no staging folder left
}

TEST(SynthOutput, OverwriteRefusesAFolderHoldingAnythingElse) {
  TempDir parent;
  const fs::path out = parent.path / "world";
  generate(tiny(out.string(), 1));
  const auto files = files_under(out);
  SynthOptions o = tiny(out.string(), 2);
  o.overwrite = true;
  sw::test::write_file((out / "notes.txt").string(), "mine");
  std::string err = sw::test::error_of<ConfigError>([&] { generate(o); }, "no error");
  EXPECT_NE(err.find((out / "notes.txt").string()), std::string::npos) << err;
  EXPECT_NE(err.find("nothing was changed"), std::string::npos) << err;
  EXPECT_EQ(sw::test::read_file((out / "notes.txt").string()), "mine");
  fs::remove(out / "notes.txt");
  EXPECT_EQ(files_under(out), files);
  // a table folder that synth did not write (real nuScenes tables, say) is not replaced either
  sw::test::write_file((out / "v1.0-mini/log.json").string(), "[\n{\"token\": \"a\", \"vehicle\": \"n015\"}\n]\n");
  err = sw::test::error_of<ConfigError>([&] { generate(o); }, "no error");
  EXPECT_NE(err.find((out / "v1.0-mini/log.json").string()), std::string::npos) << err;
  EXPECT_TRUE(fs::exists(out / "v1.0-mini/log.json"));
  EXPECT_TRUE(fs::exists(out / "v1.0-synth/sample.json"));
  EXPECT_EQ(names_in(parent.path), std::vector<std::string>{"world"});
}

TEST(SynthOutput, AFailedRunLeavesTheOldWorldAndNoStagingFolder) {
  TempDir parent;
  const fs::path out = parent.path / "world";
  generate(tiny(out.string(), 1));
  const auto files = files_under(out);
  const std::string samples = sw::test::read_file((out / "v1.0-synth/sample.json").string());
  SynthOptions o = tiny(out.string(), 2);
  o.overwrite = true;
  o.on_progress = [](int done, int) {
    if (done == 2) throw StopRun{};  // after key frames were written into the staging folder
  };
  EXPECT_THROW(generate(o), StopRun);
  EXPECT_EQ(files_under(out), files);
  EXPECT_EQ(sw::test::read_file((out / "v1.0-synth/sample.json").string()), samples);
  EXPECT_EQ(names_in(parent.path), std::vector<std::string>{"world"});
  o.out = (parent.path / "new").string();  // into a new folder: nothing at all is left
  EXPECT_THROW(generate(o), StopRun);
  EXPECT_EQ(names_in(parent.path), std::vector<std::string>{"world"});
  // on_progress sees every key frame, in order
  std::vector<int> seen;
  o.on_progress = [&](int done, int total) {
    seen.push_back(done);
    EXPECT_EQ(total, 3);
  };
  generate(o);
  EXPECT_EQ(seen, (std::vector<int>{1, 2, 3}));
  EXPECT_TRUE(fs::exists(parent.path / "new/v1.0-synth/sample.json"));
  EXPECT_EQ(names_in(parent.path), (std::vector<std::string>{"new", "world"}));
}

TEST(SynthOutput, AbsentEmptyAndUnusableFolders) {
  TempDir parent;
  const fs::path nested = parent.path / "a/b/world";  // parents are created
  generate(tiny(nested.string() + "/", 1));           // a trailing separator names the same folder
  EXPECT_TRUE(fs::exists(nested / "v1.0-synth/sample.json"));
  EXPECT_EQ(names_in(parent.path / "a/b"), std::vector<std::string>{"world"});
  fs::create_directories(parent.path / "empty");
  generate(tiny((parent.path / "empty").string(), 1));
  EXPECT_TRUE(fs::exists(parent.path / "empty/gts/scene-0001"));
  sw::test::write_file((parent.path / "file").string(), "x");
  std::string err = sw::test::error_of<ConfigError>([&] { generate(tiny((parent.path / "file").string(), 1)); });
  EXPECT_NE(err.find("is not a folder"), std::string::npos) << err;
  SynthOptions bad = tiny((parent.path / "v").string(), 1);
  for (const char* name : {"", "gts", "a/b", ".."}) {
    bad.version = name;
    err = sw::test::error_of<ConfigError>([&] { generate(bad); });
    EXPECT_NE(err.find("--version-name"), std::string::npos) << name << ": " << err;
  }
  EXPECT_FALSE(fs::exists(parent.path / "v"));
}

// ---- the CLI ----------------------------------------------------------------------------------------------------

TEST(SynthCli, WritesDatasetAndRejectsBadSize) {
  if (!fs::exists(sw::test::sw_bin())) GTEST_SKIP() << "sparseworld binary not built";
  TempDir dir;
  auto r = sw::test::run(sw::test::sw_bin() + " synth --out " + dir.path.string() +
                         " --scenes 1 --samples-per-scene 2 --image-size 48x32 --seed 2 --threads 2 --lidar");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir / "v1.0-synth/sample_data.json"));
  EXPECT_EQ(sw::test::read_file(dir / "splits/train.txt"), "# synthetic train scenes (sparseworld synth --seed 2)\nscene-0001\n");
  EXPECT_EQ(sw::test::read_file(dir / "splits/val.txt"), "# synthetic val scenes (sparseworld synth --seed 2)\n");
  int lidar_files = 0;
  for (auto& e : fs::directory_iterator(dir / "samples/LIDAR_TOP")) lidar_files += e.path().string().size() > 0;
  EXPECT_EQ(lidar_files, 2);
  auto bad = sw::test::run(sw::test::sw_bin() + " synth --out " + dir.path.string() + " --image-size 48by32");
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_NE(bad.output.find("--image-size"), std::string::npos);
}

// The CLI side of SynthOutput.*: a non-empty --out is a usage error (exit 2) naming the folder, --overwrite replaces
// the world (old GT folders and the demo's stamp gone) without a staging folder left next to it.
TEST(SynthCli, NonEmptyOutIsExitCode2UntilOverwrite) {
  SW_REQUIRE_CLI();
  TempDir parent;
  const fs::path out = parent.path / "world";
  const std::string cmd = sw::test::sw_bin() + " synth --out " + out.string() +
                          " --scenes 1 --samples-per-scene 2 --image-size 48x32 --threads 2";
  auto r = sw::test::run(cmd + " --seed 1");
  ASSERT_EQ(r.code, 0) << r.output;
  sw::test::write_file((out / ".demo_1x2").string(), "");
  const std::set<std::string> old_gts = gt_folders(out);
  r = sw::test::run(cmd + " --seed 2");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find(out.string()), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--overwrite"), std::string::npos) << r.output;
  EXPECT_EQ(gt_folders(out), old_gts);
  EXPECT_TRUE(fs::exists(out / ".demo_1x2"));
  r = sw::test::run(cmd + " --seed 2 --overwrite");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_FALSE(fs::exists(out / ".demo_1x2"));
  const std::set<std::string> new_gts = gt_folders(out);
  EXPECT_EQ(new_gts.size(), 2u);
  for (const auto& g : old_gts) EXPECT_EQ(new_gts.count(g), 0u) << g;
  EXPECT_EQ(names_in(parent.path), std::vector<std::string>{"world"});
}

}  // namespace
}  // namespace sw::synth
