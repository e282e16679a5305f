// Training configuration (docs/model.md §6-§8).
#pragma once
#include <string>
#include <vector>

#include "config/mult_rules.h"
#include "config/train_modes.h"
#include "core/config_schema.h"
#include "losses/loss_options.h"
#include "models/tass.h"

namespace sw {

struct LossConfig {
  PointLoss chamfer = PointLoss::kSmoothL1;  ///< smooth_l1 (reference, docs/model.md §6.1) or squared_l2 (paper)
  double pts_beta = 0.2;
  double pts_weight = 0.5;
  double cls_weight = 2.0;
  double focal_gamma = 2.0;
  double focal_alpha = 0.25;
  double empty_dist_thr = 0.2;
  double empty_weight = 3.0;
  std::vector<int64_t> half_weight_labels = {11, 15, 16};  ///< GT labels whose point weight is scaled (docs/model.md §6.1)
  double half_weight = 0.5;
  std::vector<double> cls_weights = {3, 2, 3, 2, 2, 3, 3, 2, 3, 2, 2, 1, 2, 1, 1, 1, 1};
  double traj_weight = 1.0;
  int64_t nn_chunk = 4096;            ///< rows per chunk in the CPU nearest-neighbour search

  template <class V> void visit(V& v) {
    v.choice("chamfer", chamfer, "[compat] point loss: SmoothL1 (code) or squared L2 (paper)");
    v.field("pts_beta", pts_beta, "SmoothL1 beta (m)", cfg::positive());
    v.field("pts_weight", pts_weight, "point-loss weight per direction", cfg::at_least(0));
    v.field("cls_weight", cls_weight, "focal-loss weight", cfg::at_least(0));
    v.field("focal_gamma", focal_gamma, "focal gamma", cfg::at_least(0));
    v.field("focal_alpha", focal_alpha, "focal alpha", cfg::between(0, 1));
    v.field("empty_dist_thr", empty_dist_thr, "GT points farther than this from their match get empty_weight", cfg::at_least(0));
    v.field("empty_weight", empty_weight, "weight of far GT points", cfg::at_least(0));
    v.field("half_weight_labels", half_weight_labels, "GT labels whose GT-side point weight is half_weight",
            cfg::between(0, 16));
    v.field("half_weight", half_weight, "GT-side point weight of half_weight_labels", cfg::at_least(0));
    v.field("cls_weights", cls_weights, "per-logit-column class weights (17)", cfg::at_least(0));
    v.field("traj_weight", traj_weight, "trajectory loss weight", cfg::at_least(0));
    v.field("nn_chunk", nn_chunk, "rows per chunk of the CPU nearest-neighbour search", cfg::between(1, 1 << 24));
  }
  void validate(const std::string& path) const {
    if (cls_weights.size() != 17) SW_THROW(ConfigError, "config key '", path, ".cls_weights': needs 17 values, got ", cls_weights.size());
  }
};

struct TrainConfig {
  int64_t epochs = 64;
  int64_t finetune_epoch = 5;            ///< first epoch of finetuning (docs/model.md §7.4)
  int64_t batch_size = 2;                ///< samples per process
  int64_t grad_accum = 1;
  double lr = 2e-4;
  double weight_decay = 0.01;
  double min_lr_ratio = 1e-3;
  int64_t warmup_iters = 500;
  double warmup_ratio = 1.0 / 3.0;
  double grad_clip = 5.0;
  std::vector<std::string> lr_mult;      ///< "substring=factor": lr multiplier by parameter name (none in the reference)
  std::vector<std::string> decay_mult;   ///< "substring=factor": weight-decay multiplier by parameter name
  Precision precision = Precision::kFp32;                  ///< fp32 or bf16 (autocast, CUDA only)
  OptimizerImpl optimizer_impl = OptimizerImpl::kAuto;     ///< AdamW + clipping (train/multi_tensor_adamw.h)
  SchedulingMode scheduling = SchedulingMode::kTass;       ///< tass, none, manual (models/tass.h)
  TassReduce tass_distributed = TassReduce::kAllreduce;    ///< allreduce M before assignment, or per_rank
  int64_t max_iters_per_epoch = 0;       ///< 0 = whole epoch
  int64_t log_interval = 10;
  int64_t eval_interval = 0;             ///< epochs between evaluations (+ after the last), 0 = none
  int64_t eval_max_samples = 0;          ///< evaluation hook: samples spread evenly over the split, 0 = all
  std::string best_metric = "miou/avg";  ///< evaluation scalar that picks checkpoints/best.pt ("" = no best.pt)
  int64_t checkpoint_interval = 1;       ///< epochs between checkpoints
  int64_t keep_last = 3;
  int64_t max_bad_steps = 5;             ///< consecutive non-finite losses before stopping
  LossConfig loss;

  template <class V> void visit(V& v) {
    v.field("epochs", epochs, "total epochs (pretraining + finetuning)", cfg::between(1, 100000));
    v.field("finetune_epoch", finetune_epoch, "first finetuning epoch (epochs before it pretrain)", cfg::between(0, 100000));
    v.field("batch_size", batch_size, "samples per process and step", cfg::between(1, 4096));
    v.field("grad_accum", grad_accum, "gradient accumulation steps", cfg::between(1, 4096));
    v.field("lr", lr, "AdamW learning rate", cfg::positive());
    v.field("weight_decay", weight_decay, "AdamW weight decay", cfg::at_least(0));
    v.field("min_lr_ratio", min_lr_ratio, "cosine floor as a fraction of lr", cfg::between(0, 1));
    v.field("warmup_iters", warmup_iters, "linear warm-up iterations", cfg::at_least(0));
    v.field("warmup_ratio", warmup_ratio, "warm-up starts at this fraction of the scheduled lr", cfg::between(0, 1));
    v.field("grad_clip", grad_clip, "global gradient-norm clip (0 = off)", cfg::at_least(0));
    v.field("lr_mult", lr_mult,
            "parameter groups: 'substring=factor' entries; a trainable parameter whose name contains the substring "
            "(or, for '^substring', starts with it) trains at lr x factor (longest match wins, as mmcv's "
            "custom_keys; `sparseworld config params` lists the names and factors)");
    v.field("decay_mult", decay_mult, "like lr_mult, for the weight decay");
    v.choice("precision", precision, "training precision (bf16 autocast on CUDA)");
    v.choice("optimizer_impl", optimizer_impl,
             "AdamW step and gradient clipping: one multi-tensor (foreach) launch per parameter list or LibTorch's "
             "loop per tensor; the same update and optimiser state (auto: multi_tensor on CUDA)");
    v.choice("scheduling", scheduling,
             "query timestamp scheduling (docs/model.md §7; ablation)");
    v.choice("tass_distributed", tass_distributed, "TASS statistics across ranks");
    v.field("max_iters_per_epoch", max_iters_per_epoch, "cap on iterations per epoch (0 = all)", cfg::at_least(0));
    v.field("log_interval", log_interval, "iterations between log lines", cfg::between(1, 1000000));
    v.field("eval_interval", eval_interval,
            "epochs between evaluations on data.val_split while training, plus one after the last epoch (0 = none; "
            "run sparseworld eval)", cfg::at_least(0));
    v.field("eval_max_samples", eval_max_samples,
            "evaluation hook: this many samples spread evenly over data.val_split (0 = all)", cfg::at_least(0));
    v.field("best_metric", best_metric,
            "with eval_interval > 0: the evaluation score that picks checkpoints/best.pt: miou/H or iou/H (H one of "
            "eval.horizons as 0s, 1s, 2s, 3s, or avg), higher is better; plan/l2_stp3/T, plan/l2_uniad/T, "
            "plan/col_stp3/T or plan/col_uniad/T (T = 1s, 2s, 3s), lower is better; empty = no best.pt");
    v.field("checkpoint_interval", checkpoint_interval,
            "epochs between checkpoints (with best_metric set, an epoch that evaluates writes one too)", cfg::between(1, 100000));
    v.field("keep_last", keep_last, "epoch checkpoints kept (latest.pt and best.pt are extra names)", cfg::between(1, 1000));
    v.field("max_bad_steps", max_bad_steps, "consecutive non-finite losses before stopping", cfg::between(1, 1000000));
    v.section("loss", loss, "loss terms (docs/model.md §6)");
  }
  void validate(const std::string& path) const {
    parse_mult_rules(lr_mult, path + ".lr_mult");
    parse_mult_rules(decay_mult, path + ".decay_mult");
  }
};

}  // namespace sw
