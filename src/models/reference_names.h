// Name table between our SparseWorld state (parameters + buffers) and the reference checkpoint's
// `state_dict` (docs/model.md, "Importing the authors' checkpoint"). Our modules are registered under the
// reference's names, so the table is a handful of prefix rules:
//   decoder_layers.*                      <-> pts_bbox_head.transformer.decoder.decoder_layers.*
//   init_points.weight, num_stamps_all,
//   pc_range, scene_size, voxel_size, voxel_num  <-> pts_bbox_head.<same>
//   everything else (img_backbone.*, img_neck.*, plan_head.*, ego_cross_attn.*, position_encoder.*,
//   reg_branch.*, vel_branch.*, cls_branch.*, points_scale_branch.*, traj_head.*)  <-> identical
// Reference tensors with no counterpart (never used by the forward): semantic_loss.weight.
#pragma once
#include <torch/torch.h>

#include <map>
#include <string>
#include <vector>

namespace sw {

/// Reference checkpoint name of one of our state entries.
std::string to_reference_name(const std::string& ours);

/// Our name for a reference checkpoint entry, or "" when the reference tensor is deliberately ignored.
std::string from_reference_name(const std::string& reference);

/// Reference entries that have no counterpart in our model (unused by the forward).
const std::vector<std::string>& ignored_reference_names();

/// Parameters then buffers of `module`, by our name (the state a checkpoint stores).
std::vector<std::pair<std::string, torch::Tensor>> named_state(const torch::nn::Module& module);

struct ImportReport {
  int64_t loaded = 0;                 ///< tensors copied
  std::vector<std::string> ignored;   ///< reference names skipped on purpose
  std::vector<std::string> missing;   ///< our names the reference state did not provide
};

/// Read a file written by scripts/convert_reference_checkpoint.py (torch.save of a {name: tensor} dict, zip
/// serialisation) with torch::pickle_load. Throws DataError naming the file when it is missing or malformed.
std::map<std::string, torch::Tensor> read_reference_state_file(const std::string& path);

/// A torch.save'd {name: tensor} dict (zip serialisation) read with torch::pickle_load, for any such file: `kind`
/// names it in errors ("cannot open <kind> '<path>'"), `expected` says what it should be ("'<path>' is not
/// <expected>: <reason>"). Throws DataError naming the file when it is missing, not a pickle, or not name -> tensor.
std::map<std::string, torch::Tensor> read_tensor_dict_file(const std::string& path, const std::string& kind,
                                                           const std::string& expected);

/// Copy a reference state dict (reference name -> tensor) into `module` under no_grad. Throws DataError
/// on an unknown reference name or a shape mismatch (naming both shapes); dtypes are converted.
/// `missing` lists our entries without a source (an error for the caller to judge).
ImportReport import_reference_state(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& state);

}  // namespace sw
