// Parameter groups with learning-rate and weight-decay multipliers, the trainer's version of mmcv's
// `paramwise_cfg.custom_keys` (the reference uses none, docs/model.md §8; upstream OPUS used lr_mult 0.1 for
// `img_backbone`). Config: `train.lr_mult` / `train.decay_mult`, lists of "substring=factor".
#pragma once
#include <torch/nn/module.h>
#include <torch/optim/adamw.h>

#include <string>
#include <vector>

#include "config/mult_rules.h"

namespace sw {

/// AdamW parameter groups, one per distinct (lr factor, decay factor) pair, in order of first appearance in
/// `module.named_parameters()` (trainable parameters only).
struct ParamGroups {
  std::vector<torch::optim::OptimizerParamGroup> groups;
  std::vector<double> lr_mult;             ///< per group: multiplies the scheduled lr every iteration
  std::vector<double> decay_mult;          ///< per group
  std::vector<int64_t> num_tensors;        ///< per group
  std::vector<int64_t> num_elements;       ///< per group
  std::string summary() const;             ///< one line per group, for the log
  int64_t total_tensors() const;           ///< over all groups
  int64_t total_elements() const;          ///< over all groups
};

/// Build the groups for AdamW(lr, weight_decay) from the parsed `train.lr_mult` / `train.decay_mult` rules. A rule
/// that matches no trainable parameter is a ConfigError naming the config key and the rule.
ParamGroups make_param_groups(const torch::nn::Module& module, const std::vector<MultRule>& lr_rules,
                              const std::vector<MultRule>& decay_rules, double lr, double weight_decay);

/// Set every group's lr to `lr` times its factor (called each iteration by the trainer's schedule).
void set_group_lrs(torch::optim::Optimizer& opt, const ParamGroups& groups, double lr);

}  // namespace sw
