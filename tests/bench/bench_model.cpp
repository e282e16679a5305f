// Forward time / memory figures for docs/model.md. Disabled by default (slow at the paper size); run with
//   test_models --gtest_also_run_disabled_tests --gtest_filter='ModelBenchmark.*'
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <torch/torch.h>

#include <chrono>
#include <iomanip>
#include <iostream>
#include <map>

#include "config/config.h"
#include "models/model_test_util.h"
#include "models/sparse_world.h"

namespace {

using namespace sw;

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

void bench(const std::string& config_file, int repeats, bool warmup, bool backward) {
  Config c = load_config(std::string(SW_SOURCE_DIR) + "/" + config_file);
  const int64_t h = c.data.input_size[0], w = c.data.input_size[1];
  const double rss0 = peak_rss_mb();
  torch::manual_seed(0);
  SparseWorld model(c.model, h, w);
  std::map<std::string, int64_t> groups;
  int64_t total = 0;
  for (const auto& p : model->named_parameters()) {
    auto key = p.key().substr(0, p.key().find('.'));
    if (key == "decoder_layers") key += "." + p.key().substr(15, p.key().find('.', 15) - 15);
    groups[key] += p.value().numel();
    total += p.value().numel();
  }
  std::cout << "== " << config_file << " (" << h << "x" << w << ", threads " << torch::get_num_threads() << ")\n";
  for (const auto& [k, n] : groups) std::cout << "  params " << std::left << std::setw(22) << k << n << "\n";
  std::cout << "  params total " << total << std::endl;

  const int64_t tv = c.model.num_frames * c.model.num_views;
  SparseWorldInputs in;
  in.images = torch::randn({1, tv, 3, h, w});
  in.ego2img = test::ring_cameras(1, c.model.num_frames, c.model.num_views, h, w);
  in.ego_state = torch::randn({1, c.model.ego_state_dim});
  in.stamps = block_stamps(c.model);
  in.temporal_mask = true;
  in.forecast_steps = c.model.num_future_frames();
  model->eval();
  {
    torch::NoGradGuard ng;
    if (warmup) model(in);
    double w0 = wall_seconds(), c0 = cpu_seconds();
    for (int i = 0; i < repeats; ++i) model(in);
    std::cout << "  inference forward (B=1, all " << tv << " images, " << in.forecast_steps
              << " SCF steps): wall " << (wall_seconds() - w0) / repeats << " s, cpu " << (cpu_seconds() - c0) / repeats
              << " s; peak RSS " << peak_rss_mb() << " MB (before the model " << rss0 << " MB)" << std::endl;
    auto feats = model->extract_features(in.images);
    w0 = wall_seconds();
    c0 = cpu_seconds();
    for (int i = 0; i < repeats; ++i) model->forward_head(feats, in);
    std::cout << "  of which the head (decoder + SCF): wall " << (wall_seconds() - w0) / repeats << " s, cpu "
              << (cpu_seconds() - c0) / repeats << " s" << std::endl;
  }
  if (backward) {
    model->train();
    in.temporal_mask = true;
    const double w0 = wall_seconds(), c0 = cpu_seconds();
    auto out = model(in);
    auto loss = out.init_points.sum() + out.traj.sum();
    for (auto& l : out.layer_logits) loss = loss + l.sigmoid().mean();
    for (auto& f : out.forecasts) loss = loss + f.logits.sigmoid().mean() + f.points.mean();
    loss.backward();
    std::cout << "  training forward+backward (B=1): wall " << wall_seconds() - w0 << " s, cpu " << cpu_seconds() - c0
              << " s; peak RSS " << peak_rss_mb() << " MB" << std::endl;
  }
}

// Decoder + SCF only, on random features in kernel layout (no backbone): the head cost at the paper size.
void bench_head(const std::string& config_file) {
  Config c = load_config(std::string(SW_SOURCE_DIR) + "/" + config_file);
  const int64_t h = c.data.input_size[0], w = c.data.input_size[1];
  torch::manual_seed(0);
  SparseWorld model(c.model, h, w);
  model->eval();
  std::vector<torch::Tensor> feats;
  int64_t hh = h / 4, ww = w / 4;
  for (int64_t l = 0; l < c.model.num_levels; ++l, hh = (hh + 1) / 2, ww = (ww + 1) / 2)
    feats.push_back(torch::randn({c.model.num_frames * c.model.num_groups, c.model.num_views, hh, ww,
                                  c.model.embed_dims / c.model.num_groups}));
  SparseWorldInputs in;
  in.ego2img = test::ring_cameras(1, c.model.num_frames, c.model.num_views, h, w);
  in.ego_state = torch::randn({1, c.model.ego_state_dim});
  in.stamps = block_stamps(c.model);
  in.temporal_mask = true;
  in.forecast_steps = c.model.num_future_frames();
  torch::NoGradGuard ng;
  const double rss0 = peak_rss_mb(), w0 = wall_seconds(), c0 = cpu_seconds();
  auto out = model->forward_head(feats, in);
  std::cout << "== " << config_file << " head only (decoder " << c.model.num_layers << " layers + " << in.forecast_steps
            << " SCF steps, B=1, threads " << torch::get_num_threads() << "): wall " << wall_seconds() - w0
            << " s, cpu " << cpu_seconds() - c0 << " s; peak RSS " << peak_rss_mb() << " MB (before " << rss0
            << " MB)" << std::endl;
  EXPECT_EQ(out.traj.size(1), c.model.num_future_frames());
}

TEST(ModelBenchmark, DISABLED_PaperHead) { bench_head("configs/sparseworld_r50_704x256.yaml"); }
TEST(ModelBenchmark, DISABLED_TinyConfig) { bench("configs/tiny.yaml", 5, true, true); }
TEST(ModelBenchmark, DISABLED_PaperConfig) { bench("configs/sparseworld_r50_704x256.yaml", 1, false, false); }

}  // namespace
