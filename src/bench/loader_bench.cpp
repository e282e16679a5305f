// Input-pipeline throughput benchmark (see loader_bench.h).
#include "bench/loader_bench.h"

#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>
#include <tuple>
#include <vector>

#include <spdlog/spdlog.h>

#include "core/cpu_allocator.h"
#include "core/error.h"
#include "core/strings.h"
#include "data/dataset.h"
#include "data/image.h"
#include "io/json.h"
#include "io/json_writer.h"
#include "data/loader.h"
#include "data/photometric.h"

namespace sw {

namespace fs = std::filesystem;

MachineInfo machine_info() {
  MachineInfo m;
  m.hardware_threads = static_cast<int>(std::thread::hardware_concurrency());
  std::ifstream cpu("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpu, line)) {
    if (line.rfind("model name", 0) == 0) {
      auto c = line.find(':');
      if (c != std::string::npos) m.cpu_model = line.substr(line.find_first_not_of(" \t", c + 1));
      break;
    }
  }
  std::ifstream la("/proc/loadavg");
  if (!(la >> m.load_average_1m)) m.load_average_1m = -1;
  return m;
}

namespace {

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}


// The jitter step alone, side by side: the scalar transcription of the spec (decode planes -> per-pixel jitter ->
// normalise, the loader's path before the vector pass) and the loader's fused vectorised pass, on random pixels of
// the network input size with the draws of `images` images (every draw kind occurs). Milliseconds per image.
std::pair<double, double> time_photometric(const DataConfig& cfg, uint64_t seed, int images) {
  ImageU8 bgr;
  bgr.height = static_cast<int>(cfg.input_size[0]);
  bgr.width = static_cast<int>(cfg.input_size[1]);
  const size_t plane = static_cast<size_t>(bgr.height) * bgr.width;
  std::mt19937_64 rng(seed);
  bgr.data.resize(plane * 3);
  for (auto& v : bgr.data) v = static_cast<uint8_t>(rng() >> 56);
  std::vector<PhotometricDraw> draws;
  for (int i = 0; i < images; ++i) draws.push_back(draw_photometric(cfg.augment, rng));
  std::vector<float> out(plane * 3);
  auto time = [&](auto&& pass) {
    pass(draws[0]);  // first touch
    const auto t0 = std::chrono::steady_clock::now();
    for (const auto& d : draws) pass(d);
    return 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / images;
  };
  const double reference = time([&](const PhotometricDraw& d) {
    bgr_to_rgb_planes(bgr, out.data());
    apply_photometric_reference(out.data(), plane, d);
    normalize_planes(out.data(), plane);
  });
  const double fused = time([&](const PhotometricDraw& d) {
    photometric_normalize_bgr(bgr.data.data(), plane, d, kImageMeanRGB, kImageStdRGB, out.data());
  });
  return {reference, fused};
}

/// ms per image of decode_augmented_jpeg over `paths` with `aug`, scalar resize passes vs vector ones (files read
/// once; each path timed `reps` times, alternating so that both see the same cache state).
std::pair<double, double> time_resize(const std::vector<std::string>& paths, const ImageAug& aug, int reps) {
  std::vector<std::string> bytes;
  for (const auto& p : paths) bytes.push_back(json::read_text_file(p));  // as load_augmented_image reads them
  double t[2] = {0, 0};
  for (int r = 0; r < reps; ++r)
    for (int v = 0; v < 2; ++v) {
      ImageAug a = aug;
      a.vector_passes = v == 1;
      const auto t0 = std::chrono::steady_clock::now();
      for (size_t i = 0; i < bytes.size(); ++i) decode_augmented_jpeg(bytes[i], paths[i], a);
      t[v] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  const double n = static_cast<double>(reps) * static_cast<double>(bytes.size());
  return {1e3 * t[0] / n, 1e3 * t[1] / n};
}

/// ms for the GT point sets of `s` (attach_gt_points on a batch of one), the tensor implementation vs the loader's,
/// alternating `reps` times; and ms to read its F+1 labels.npz (semantics only, as the dataset reads them).
std::tuple<double, double, double> time_gt(OccDataset& ds, const LoadedSample& s, int reps) {
  SampleBatch b = collate({s});
  double t[2] = {0, 0};
  for (int r = 0; r < reps; ++r)
    for (int v = 0; v < 2; ++v) {
      const auto t0 = std::chrono::steady_clock::now();
      attach_gt_points(b, /*reference=*/v == 0);
      t[v] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  const TemporalSample ts = build_temporal_sample(ds.tables(), ds.sample_index(0), ds.options().temporal);
  std::vector<std::string> tokens = {ts.token};
  tokens.insert(tokens.end(), ts.future_tokens.begin(), ts.future_tokens.end());
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < reps; ++r)
    for (const auto& tok : tokens) read_occ3d_labels(occ_path(ds.options().occ_root, ts.scene, tok), /*with_masks=*/false);
  const double read = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return {1e3 * t[0] / reps, 1e3 * t[1] / reps, 1e3 * read / reps};
}

}  // namespace

LoaderBenchResult run_loader_bench(const DataConfig& cfg, const TemporalOptions& temporal,
                                   const LoaderBenchOptions& o) {
  SW_CHECK(o.samples >= 1 && o.warmup >= 0 && o.batch_size >= 1, "bench loader: samples ", o.samples, ", warmup ",
           o.warmup, ", batch size ", o.batch_size);
  LoaderBenchResult r;
  r.machine = machine_info();
  r.workers = o.workers > 0 ? o.workers : std::max(1, r.machine.hardware_threads);
  r.train = o.train;
  r.photometric = o.train && cfg.augment.photometric;
  r.extrapolate_cores = o.extrapolate_cores;

  auto tables = load_tables(cfg);
  auto ds = std::make_shared<OccDataset>(tables, cfg, temporal, o.split, o.train);
  // an extract (e.g. the real scene-0916 fixture) may lack the images of some frames: time only complete samples
  r.skipped_missing_images = static_cast<int64_t>(ds->filter([&](int32_t s) {
    TemporalSample ts = build_temporal_sample(*tables, s, temporal);
    for (const auto& c : ts.cameras)
      if (!fs::exists(fs::path(tables->dataroot) / c.filename)) return false;
    return true;
  }));
  r.dataset_samples = static_cast<int64_t>(ds->size());
  if (ds->size() == 0)
    SW_THROW(DataError, cfg.dataroot, "/", cfg.version, ": split '", o.split, "' has no temporal sample whose ",
             temporal.num_frames * kNumCameras, " images all exist (", r.skipped_missing_images, " incomplete)");
  {
    const std::string gt0 = occ_path(ds->options().occ_root, tables->scenes[tables->samples[ds->sample_index(0)].scene].name,
                                     ds->token(0));
    r.gt = o.gt == "on" || (o.gt == "auto" && fs::exists(gt0));
    ds->options().load_occ = r.gt;
  }
  ds->options().vector_resize = !o.scalar_resize;
  r.reference_gt = o.reference_gt;
  r.vector_resize = !o.scalar_resize && vector_resize_supported();
  // warm-up (untimed, calling thread): page cache, allocator, first-touch
  std::vector<std::string> first_paths;
  ImageAug first_aug;
  LoadedSample first_sample;
  for (int i = 0; i < std::max(1, o.warmup); ++i) {
    LoadedSample s = ds->get(static_cast<size_t>(i) % ds->size(), o.seed + static_cast<uint64_t>(i));
    if (i == 0) {
      r.images_per_sample = s.images.size(0);
      ImageU8 first = read_jpeg(s.image_paths.at(0));
      r.src_w = first.width;
      r.src_h = first.height;
      first_paths = s.image_paths;
      first_aug = s.aug;
      first_sample = s;
    }
  }
  // timed: whole epochs over at most `samples` samples (evenly spaced), so that no prefetched work is left
  // running when the clock stops (the CPU time then covers exactly the samples counted)
  if (ds->size() > static_cast<size_t>(o.samples)) {
    std::vector<char> keep(tables->samples.size(), 0);
    for (int k = 0; k < o.samples; ++k) keep[ds->sample_index(static_cast<size_t>(k) * ds->size() / o.samples)] = 1;
    ds->filter([&](int32_t s) { return keep[s] != 0; });
  }
  LoaderOptions lo;
  lo.batch_size = o.batch_size;
  lo.shuffle = true;
  lo.seed = o.seed;
  lo.num_workers = r.workers;
  lo.prefetch = static_cast<int>(cfg.prefetch);
  lo.skip_corrupt = false;
  r.gt_points = lo.build_gt_points = r.train && r.gt;  // what the trainer's loader does
  r.pinned = lo.pin_memory = r.train && can_pin_memory();
  lo.reference_gt_points = o.reference_gt;
  r.single_threaded_workers = lo.single_threaded_workers = o.single_threaded_workers;
  DataLoader loader(ds, lo);
  const int64_t epochs = (o.samples + static_cast<int64_t>(ds->size()) - 1) / static_cast<int64_t>(ds->size());
  int64_t loaded = 0;
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = cpu_seconds();
  for (int64_t e = 0; e < epochs; ++e) {
    loader.start_epoch(e);
    while (auto b = loader.next()) loaded += b->size();
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.cpu_seconds = cpu_seconds() - c0;
  r.samples = loaded;
  r.samples_per_second = r.samples / r.seconds;
  r.samples_per_cpu_second = r.cpu_seconds > 0 ? r.samples / r.cpu_seconds : 0;
  r.extrapolated_samples_per_second = r.samples_per_cpu_second * o.extrapolate_cores;
  if (r.photometric)
    std::tie(r.photometric_ms_reference, r.photometric_ms) =
        time_photometric(cfg, o.seed, static_cast<int>(std::max<int64_t>(r.images_per_sample, 6)));
  std::tie(r.resize_ms_scalar, r.resize_ms_vector) = time_resize(first_paths, first_aug, 2);
  if (r.gt) std::tie(r.gt_points_ms_reference, r.gt_points_ms, r.occ_read_ms) = time_gt(*ds, first_sample, 3);
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  r.peak_rss_mb = static_cast<double>(ru.ru_maxrss) / 1024.0;
  return r;
}

std::string loader_bench_json(const LoaderBenchResult& r, const std::string& config_hash) {
  json::Writer w;
  w.begin_object();
  auto add = [&w](const char* k, const auto& v) { w.member(k, v); };
  auto n = [&w](const char* k, double v) { w.key(k).number(v); };
  add("mode", "loader");
  add("cpu_model", r.machine.cpu_model);
  add("hardware_threads", r.machine.hardware_threads);
  n("load_average_1m", r.machine.load_average_1m);
  add("config_hash", config_hash);
  add("workers", r.workers);
  add("train_augmentation", bool(r.train));
  add("photometric", bool(r.photometric));
  add("gt", bool(r.gt));
  add("gt_points", bool(r.gt_points));
  add("pinned", bool(r.pinned));
  add("single_threaded_workers", bool(r.single_threaded_workers));
  add("malloc_tuning", bool(malloc_tuning().active));  // SW_MALLOC_TUNING=default: glibc's own
  n("peak_rss_mb", r.peak_rss_mb);
  add("images_per_sample", r.images_per_sample);
  add("source_image", std::to_string(r.src_w) + "x" + std::to_string(r.src_h));
  add("dataset_samples", r.dataset_samples);
  add("samples_without_all_images", r.skipped_missing_images);
  add("timed_samples", r.samples);
  n("seconds", r.seconds);
  n("cpu_seconds", r.cpu_seconds);
  n("samples_per_second", r.samples_per_second);
  n("samples_per_cpu_second", r.samples_per_cpu_second);
  if (r.photometric) {
    n("photometric_ms_per_image_scalar_reference", r.photometric_ms_reference);
    n("photometric_ms_per_image", r.photometric_ms);
  }
  add("vector_resize", bool(r.vector_resize));
  n("decode_resize_ms_per_image_scalar", r.resize_ms_scalar);
  n("decode_resize_ms_per_image_vector", r.resize_ms_vector);
  if (r.gt) {
    add("reference_gt_points", bool(r.reference_gt));
    n("gt_points_ms_per_sample_reference", r.gt_points_ms_reference);
    n("gt_points_ms_per_sample", r.gt_points_ms);
    n("occ_read_ms_per_sample", r.occ_read_ms);
  }
  add("extrapolated_cores", r.extrapolate_cores);
  n("extrapolated_samples_per_second", r.extrapolated_samples_per_second);
  return w.end_object().str();
}

}  // namespace sw
