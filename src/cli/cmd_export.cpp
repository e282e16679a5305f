// `sparseworld export --config C --checkpoint K --out model.pt [--device cpu|cuda] [--batch B] [--verify]
//  [--save-io FILE]`: the whole inference path as a TorchScript module (docs/deploy.md).
#include <spdlog/spdlog.h>
#include <torch/cuda.h>
#include <torch/torch.h>

#include <chrono>
#include <functional>
#include <fstream>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "deploy/inference_path.h"
#include "deploy/torchscript_export.h"

namespace {

struct ExportArgs {
  std::string checkpoint, out, device = "cpu", save_io;
  int64_t batch = 1, bench = 0;
  bool verify = false;
};

sw::cli::Register register_export{
    {"export", "Export the inference path (images -> 7 occupancy grids + trajectory) as a TorchScript module",
     [](CLI::App& app) -> std::function<int()> {
       auto cfg = std::make_shared<sw::cli::ConfigOptions>();
       auto a = std::make_shared<ExportArgs>();
       cfg->add_to(app);
       app.add_option("--checkpoint,-k", a->checkpoint, "checkpoint (training or imported)")->required();
       app.add_option("--out,-o", a->out, "output TorchScript file (e.g. model.pt)")->required();
       app.add_option("--device", a->device, "device the module runs on (the module is device-specific)")
           ->capture_default_str()
           ->check(CLI::IsMember({"cpu", "cuda"}));
       app.add_option("--batch", a->batch, "batch size baked into the module")
           ->capture_default_str()
           ->check(sw::cli::positive());
       app.add_flag("--verify", a->verify,
                    "run the saved module and the eager model on the same random inputs and compare");
       app.add_option("--bench", a->bench,
                      "after --verify: time N runs each of the eager path and the saved module (ms per run)")
           ->check(sw::cli::at_least(0));
       app.add_option("--save-io", a->save_io,
                      "write those inputs and the eager outputs (torch.load-able dict) for tests/python/check_exported.py");
       return [cfg, a]() {
         sw::Config c = sw::load_config(cfg->paths, cfg->overrides);
         const torch::Device dev = sw::parse_device(a->device);
         auto model = sw::load_inference_model(c, a->checkpoint, torch::kCPU);
         sw::ExportOptions o;
         o.batch = a->batch;
         o.device = dev;
         o.checkpoint = a->checkpoint;
         const auto t0 = std::chrono::steady_clock::now();
         auto module = sw::export_torchscript(model, c, o);
         sw::save_exported(module, a->out);
         const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
         spdlog::info("export: wrote {} ({} device, batch {}) in {:.1f} s", a->out, dev.str(), a->batch, secs);
         if (!a->verify && a->save_io.empty()) return 0;

         auto loaded = torch::jit::load(a->out, dev);
         loaded.eval();
         const auto in = sw::example_inputs(c, a->batch, 2024);
         torch::NoGradGuard ng;
         model->to(dev);
         auto ref = sw::run_inference(model, in[0].to(dev), in[1].to(dev), in[2].to(dev),
                                      sw::inference_settings(model, c));
         auto out = loaded.forward({in[0].to(dev), in[1].to(dev), in[2].to(dev)}).toTuple();
         const auto occ = out->elements()[0].toTensor().cpu(), traj = out->elements()[1].toTensor().cpu();
         const int64_t differ = (occ != ref.occupancy.cpu()).sum().item<int64_t>();
         const double dtraj = (traj - ref.trajectory.cpu()).abs().max().item<double>();
         spdlog::info("export --verify: {} of {} labels differ, trajectory max abs diff {:.3g} m (eager on {})", differ,
                      occ.numel(), dtraj, dev.str());
         if (!a->save_io.empty()) {
           c10::Dict<std::string, torch::Tensor> io;
           io.insert("images", in[0]);
           io.insert("ego2img", in[1]);
           io.insert("ego_state", in[2]);
           io.insert("occupancy", ref.occupancy.cpu());
           io.insert("trajectory", ref.trajectory.cpu());
           const auto bytes = torch::pickle_save(c10::IValue(io));
           std::ofstream f(a->save_io, std::ios::binary);
           f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
           SW_CHECK(f.good(), "export: cannot write ", a->save_io);
           spdlog::info("export: wrote inputs and eager outputs to {}", a->save_io);
         }
         if (a->bench > 0) {
           auto time_ms = [&](const std::function<void()>& fn) {
             fn();  // warm-up (the TorchScript profiling executor optimises on its first runs)
             fn();
             const auto t = std::chrono::steady_clock::now();
             for (int64_t i = 0; i < a->bench; ++i) fn();
             if (dev.is_cuda()) torch::cuda::synchronize();
             return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count() /
                    static_cast<double>(a->bench);
           };
           const auto settings = sw::inference_settings(model, c);
           const double eager = time_ms([&] {
             auto r = sw::run_inference(model, in[0].to(dev), in[1].to(dev), in[2].to(dev), settings);
             (void)r.occupancy.cpu();
           });
           const double script = time_ms([&] {
             auto o2 = loaded.forward({in[0].to(dev), in[1].to(dev), in[2].to(dev)}).toTuple();
             (void)o2->elements()[0].toTensor().cpu();
           });
           spdlog::info("export --bench: {} runs on {}: eager {:.1f} ms, TorchScript {:.1f} ms per sample (batch {})",
                        a->bench, dev.str(), eager, script, a->batch);
         }
         const bool ok = dev.is_cpu() ? differ == 0 && dtraj < 1e-4
                                      : differ <= occ.numel() / 1000 && dtraj < 1e-3;
         return a->verify && !ok ? 1 : 0;
       };
     }}};

}  // namespace
