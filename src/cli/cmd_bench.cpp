// `sparseworld bench --mode <mode>`: throughput benchmarks, one function per mode (dispatch table below).
//   loader: input pipeline samples/s and the per-core rate (src/bench/loader_bench.h).
//   infer:  whole-model inference latency/FPS, every variant side by side with the plain path (bench/model_bench.h).
//   train:  one optimiser step (forward, losses, backward, AdamW) per variant and phase: samples/s, peak memory.
#include <functional>
#include <iostream>
#include <map>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "core/strings.h"
#include "bench/loader_bench.h"
#include "bench/model_bench.h"

namespace {

struct BenchArgs {
  std::string mode = "loader";
  sw::cli::ConfigOptions config;
  sw::LoaderBenchOptions loader;
  sw::ModelBenchOptions model;
  std::string variants;
  bool test_transform = false;
};

// ---- mode: loader ---------------------------------------------------------------------------------
void add_loader_options(CLI::App& app, BenchArgs& a) {
  app.add_option("--workers", a.loader.workers, "[loader] loader threads (0 = one per hardware thread)")
      ->capture_default_str()->check(CLI::Range(0, 1024));
  app.add_option("--samples", a.loader.samples, "[loader] samples to time (whole epochs over at most this many)")
      ->capture_default_str()->check(CLI::Range(1, 1000000));
  app.add_option("--warmup", a.loader.warmup, "[loader] untimed samples loaded first")->capture_default_str()
      ->check(CLI::Range(0, 1000));
  app.add_option("--batch-size", a.loader.batch_size, "[loader] samples per batch")->capture_default_str()
      ->check(CLI::Range(1, 1024));
  app.add_option("--split", a.loader.split, "[loader] scenes: all, an official split name or a scene-list file")
      ->capture_default_str();
  app.add_option("--gt", a.loader.gt, "[loader] load the Occ3D GT too: on, off, auto (when the files exist)")
      ->capture_default_str()->check(CLI::IsMember({"on", "off", "auto"}));
  app.add_flag("--test-transform", a.test_transform, "[loader] the test transform instead of training augmentation");
  app.add_flag("!--worker-omp-teams", a.loader.single_threaded_workers,
               "[loader] let every worker thread open OpenMP teams of all cores (instead of one thread each; for "
               "comparison)");
  app.add_flag("--scalar-resize", a.loader.scalar_resize,
               "[loader] run the loader on the scalar resize passes instead of the AVX2 ones (for comparison)");
  app.add_flag("--reference-gt", a.loader.reference_gt,
               "[loader] build the GT point sets with the tensor reference implementation instead of the loader's "
               "(for comparison)");
  app.add_option("--extrapolate-cores", a.loader.extrapolate_cores, "[loader] cores of the host to extrapolate to")
      ->capture_default_str()->check(CLI::Range(1, 4096));
}

int run_loader(BenchArgs& a) {
  sw::Config cfg = sw::load_config(a.config.paths, a.config.overrides);
  sw::TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  a.loader.train = !a.test_transform;
  a.loader.seed = static_cast<uint64_t>(cfg.seed);
  sw::LoaderBenchResult r = sw::run_loader_bench(cfg.data, temporal, a.loader);
  std::cout << sw::loader_bench_json(r, sw::config_hash(cfg)) << std::endl;
  return 0;
}

// ---- modes: infer, train ------------------------------------------------------------------------
void add_model_options(CLI::App& app, BenchArgs& a) {
  app.add_option("--device", a.model.device, "[infer, train] cpu, cuda or auto")->capture_default_str();
  app.add_option("--steps", a.model.steps, "[infer, train] timed iterations per variant")->capture_default_str()
      ->check(CLI::Range(1, 100000));
  app.add_option("--model-warmup", a.model.warmup, "[infer, train] untimed iterations per variant")->capture_default_str()
      ->check(CLI::Range(0, 1000));
  app.add_option("--batch", a.model.batch, "[infer, train] samples per forward")->capture_default_str()
      ->check(CLI::Range(1, 256));
  app.add_option("--variants", a.variants, "[infer, train] comma-separated variant names (default: all for the device)");
  app.add_flag("!--no-voxelize", a.model.with_voxelize, "[infer] time the network only (no voxelisation)");
  app.add_option("--profile", a.model.profile_dir,
                 "[infer, train] after timing, profile each variant with LibTorch's profiler: DIR/<variant>.md "
                 "(CUDA kernels, CPU operators) and DIR/<variant>.trace.json");
  app.add_option("--profile-iters", a.model.profile_iters, "[infer, train] iterations profiled per variant")
      ->capture_default_str()->check(CLI::Range(1, 1000));
  app.add_option("--phase", a.model.phase, "[train] pretrain, finetune (K = F forecast steps) or both")
      ->capture_default_str()->check(CLI::IsMember({"pretrain", "finetune", "both"}));
}

// infer and train share everything but the benchmark function
int run_model_bench(BenchArgs& a, sw::ModelBenchReport (*bench)(const sw::Config&, const sw::ModelBenchOptions&)) {
  sw::Config cfg = sw::load_config(a.config.paths, a.config.overrides);
  if (!a.variants.empty()) a.model.variants = sw::split(a.variants, ',');
  sw::ModelBenchReport r = bench(cfg, a.model);
  std::cerr << r.table();
  std::cout << r.json() << std::endl;
  return 0;
}

int run_infer(BenchArgs& a) { return run_model_bench(a, sw::run_infer_bench); }
int run_train(BenchArgs& a) { return run_model_bench(a, sw::run_train_bench); }

// ---- dispatch -------------------------------------------------------------------------------------
const std::map<std::string, std::function<int(BenchArgs&)>>& modes() {
  static const std::map<std::string, std::function<int(BenchArgs&)>> m = {{"loader", run_loader}, {"infer", run_infer}, {"train", run_train}};
  return m;
}

sw::cli::Register register_bench{{"bench", "Throughput benchmarks (prints one JSON object)",
                       [](CLI::App& app) -> std::function<int()> {
                         auto a = std::make_shared<BenchArgs>();
                         std::vector<std::string> names;
                         for (const auto& kv : modes()) names.push_back(kv.first);
                         app.add_option("--mode", a->mode, "what to measure")
                             ->required()
                             ->check(CLI::IsMember(names));
                         a->config.add_to(app, /*required=*/false);
                         add_loader_options(app, *a);
                         add_model_options(app, *a);
                         return [a]() { return modes().at(a->mode)(*a); };
                       }}};

}  // namespace
