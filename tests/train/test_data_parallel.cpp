// Data parallelism is exact: two Gloo processes with batch b each reach the parameters of one process with
// batch 2b (the loss normalisers N_g / N_p are all-reduced, rank r reads samples r, r + W, ... of the global
// batch order, the initial parameters are broadcast, gradients averaged).
#include <torch/torch.h>

#include <algorithm>
#include <cstdlib>

#include "config/config.h"
#include "models/sparse_world.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "train/process_launch.h"
#include "train/trainer.h"
#include "train_fixtures.h"

namespace sw {
namespace {

const char* kWorkerVar = "SW_DP_WORKER_DIR";  // set for the spawned processes: their work_dir
const char* kDataVar = "SW_DP_DATA";          // the dataset the parent generated

bool is_dp_worker() { return std::getenv(kWorkerVar) != nullptr; }

/// The tiny model, dropout 0 (the only randomness of a training forward), `batch` samples per process;
/// 3 epochs (pretraining + 2 finetuning epochs with forecasts, temporal mask and TASS) of 4 samples. BatchNorm
/// statistics frozen (norm_eval): batch statistics are per process (no SyncBatchNorm), so with BatchNorm in training
/// mode two processes of batch b normalise differently from one of batch 2b, by design. The ResNet is frozen too: with
/// frozen statistics its random init is un-normalised, its activations grow large, and AdamW turns the rounding
/// differences of a batch-2 against a batch-1 convolution into steps of the size of the learning rate (measured
/// 2.2e-3 against 3.1e-3 of total movement on full-size inputs); everything the data parallelism does (sharding,
/// global loss normalisers, gradient all-reduce, TASS statistics) is in the trained rest of the model.
Config dp_config(const std::string& data, const std::string& work_dir, int64_t batch) {
  return load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml",
                     {"work_dir=" + work_dir, "data.dataroot=" + data, "data.train_split=all", "data.val_split=all",
                      "data.source_size=[54,96]", "data.input_size=[32,64]", "data.num_workers=1",
                      "model.num_query=16", "model.num_fu_query=[4,4,4,4,4,4]", "model.num_layers=2",
                      "model.num_refines=[1,4]", "model.embed_dims=32", "model.backbone.fpn_channels=32",
                      "model.num_heads=2", "model.ffn_dims=32", "model.dropout=0", "model.backbone.norm_eval=true",
                      "model.backbone.frozen_stages=4", "train.epochs=3",
                      "train.finetune_epoch=1", "train.warmup_iters=2", "train.log_interval=1",
                      "train.max_iters_per_epoch=0", "train.batch_size=" + std::to_string(batch)});
}

std::map<std::string, torch::Tensor> params_of(const std::string& ckpt, const Config& cfg) {
  SparseWorld m(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
  CheckpointReader(ckpt).load_module("model/", *m);
  std::map<std::string, torch::Tensor> out;
  for (auto& p : m->named_parameters()) out[p.key()] = p.value().detach().clone();
  out["num_stamps_all"] = m->num_stamps_all.clone();
  return out;
}

// Runs inside each of the two processes that DataParallel.TwoProcessesMatchOneWithDoubleBatch starts.
TEST(DataParallelWorker, TrainBatchOne) {
  if (!is_dp_worker()) GTEST_SKIP() << "runs only inside the processes started by DataParallel.TwoProcesses...";
  Config c = dp_config(std::getenv(kDataVar), std::getenv(kWorkerVar), 1);
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  auto r = train(c, o);
  EXPECT_EQ(r.global_step, 6);  // 3 epochs x (4 samples / (2 ranks x batch 1))
  EXPECT_EQ(r.skipped_steps, 0);
}

TEST(DataParallel, TwoProcessesMatchOneWithDoubleBatch) {
  if (is_dp_worker()) GTEST_SKIP() << "parent-only test";
  bool gloo = false;
  for (const auto& b : available_backends()) gloo = gloo || b == "gloo";
  if (!gloo) GTEST_SKIP() << "this build has no Gloo backend";
  test::TempDir dir;
  const std::string data = test::small_synth_dataset();  // 4 training samples with train_split=all

  // one process, batch 2
  Config one = dp_config(data, dir / "one", 2);
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  auto r1 = train(one, o);
  ASSERT_EQ(r1.global_step, 6);

  // two processes, batch 1 each (rank 0 writes the checkpoint)
  const std::string two_dir = dir / "two";
  int rc = launch_processes({self_executable(), "--gtest_filter=DataParallelWorker.TrainBatchOne", "--gtest_brief=1"}, 2,
                            free_tcp_port(), {{kWorkerVar, two_dir}, {kDataVar, data}});
  ASSERT_EQ(rc, 0) << "a worker process failed (see its output above)";
  Config two = dp_config(data, two_dir, 1);
  const std::string ckpt2 = two_dir + "/checkpoints/latest.pt";
  ASSERT_TRUE(test::fs::exists(ckpt2));

  // the initial parameters (same seed) for scale: training must have moved them far more than the tolerance
  torch::manual_seed(static_cast<uint64_t>(one.seed));
  SparseWorld init(one.model, one.data.input_size[0], one.data.input_size[1]);
  std::map<std::string, torch::Tensor> p0;
  for (auto& p : init->named_parameters()) p0[p.key()] = p.value().detach().clone();

  auto pa = params_of(r1.last_checkpoint, one), pb = params_of(ckpt2, two);
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_TRUE(torch::equal(pa.at("num_stamps_all"), pb.at("num_stamps_all")))
      << "the TASS statistics differ: the ranks' matches do not add up to the single process's";
  // The key bias of every attention (the middle third of in_proj_bias) has a mathematically zero gradient
  // (softmax is shift-invariant), so any difference there is AdamW acting on rounding noise: it is reported
  // separately (measured: 0, the gradients are exactly zero) and kept out of the comparison.
  // The ego cross-attention's in_proj_bias has tiny gradients: AdamW's division by sqrt(v) turns rounding
  // differences of the reduction order into steps of up to the learning rate (6 steps x 1e-3 at most). Measured
  // 3.5e-5 to 2.2e-4 over runs on the netlib reference BLAS and on OpenBLAS (whose kernels sum a batch-2 and a
  // batch-1 product in other orders; docs/performance.md, "CPU BLAS"); every other tensor 9e-6 or less on both.
  const std::string noisy = "ego_cross_attn.attention.attn.in_proj_bias";
  double max_diff = 0, max_moved = 0, key_bias_diff = 0, noisy_diff = 0;
  std::string worst;
  std::vector<std::pair<double, std::string>> all;
  for (auto& [k, v] : pa) {
    if (k == "num_stamps_all") continue;
    torch::Tensor a = v, b = pb.at(k), a0 = p0.at(k);
    if (k.size() >= 14 && k.compare(k.size() - 14, 14, "in_proj_bias") == 0) {
      const int64_t e = v.size(0) / 3;
      key_bias_diff = std::max(key_bias_diff, (a.narrow(0, e, e) - b.narrow(0, e, e)).abs().max().item<double>());
      a = torch::cat({a.narrow(0, 0, e), a.narrow(0, 2 * e, e)});
      b = torch::cat({b.narrow(0, 0, e), b.narrow(0, 2 * e, e)});
      a0 = torch::cat({a0.narrow(0, 0, e), a0.narrow(0, 2 * e, e)});
    }
    const double d = (a - b).abs().max().item<double>();
    all.emplace_back(d, k);
    max_moved = std::max(max_moved, (a - a0).abs().max().item<double>());
    if (k == noisy) {
      noisy_diff = d;
      continue;
    }
    if (d > max_diff) {
      max_diff = d;
      worst = k;
    }
  }
  std::sort(all.rbegin(), all.rend());
  for (size_t i = 0; i < std::min<size_t>(5, all.size()); ++i) std::printf("  %.3g %s\n", all[i].first, all[i].second.c_str());
  std::printf("data parallel: attention key biases differ by up to %.3g\n", key_bias_diff);
  std::printf("data parallel: max |p(1 proc, batch 2) - p(2 procs, batch 1)| = %.3g (%s), %s %.3g; "
              "max |p - p_init| = %.3g\n",
              max_diff, worst.c_str(), noisy.c_str(), noisy_diff, max_moved);
  ASSERT_TRUE(pa.count(noisy)) << "the model has no " << noisy << ": update the test";
  EXPECT_LT(max_diff, 1e-4) << "worst parameter " << worst;
  EXPECT_LT(noisy_diff, 1e-3) << noisy;
  EXPECT_GT(max_moved, 1e-3) << "training did not move the parameters: the comparison would prove nothing";
}

}  // namespace
}  // namespace sw
