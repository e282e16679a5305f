// The mode keys of `train` that the trainer acts on (docs/config.md), as enums; TASS's modes are
// models/tass.h's, the point loss losses/loss_options.h's.
#pragma once
#include "core/choice.h"

namespace sw {

/// train.precision: float32 throughout, or bfloat16 autocast (CUDA only).
enum class Precision { kFp32, kBf16 };
/// train.optimizer_impl (train/multi_tensor_adamw.h): auto = multi-tensor when the parameters live on CUDA,
/// LibTorch's per-tensor loop otherwise (on the CPU the two are the same operations).
enum class OptimizerImpl { kAuto, kMultiTensor, kPerTensor };

template <>
struct ChoiceNames<Precision> {
  static constexpr Named<Precision> list[] = {{Precision::kFp32, "fp32"}, {Precision::kBf16, "bf16"}};
};
template <>
struct ChoiceNames<OptimizerImpl> {
  static constexpr Named<OptimizerImpl> list[] = {{OptimizerImpl::kAuto, "auto"},
                                                  {OptimizerImpl::kMultiTensor, "multi_tensor"},
                                                  {OptimizerImpl::kPerTensor, "per_tensor"}};
};

}  // namespace sw
