// `sparseworld export`: the whole inference path (deploy/inference_path.h) as a TorchScript module.
//
// The model is a C++ torch::nn::Module, which cannot be scripted, so it is TRACED with the C++ tracer
// (torch::jit::tracer::trace) against a torch::jit::Module that holds every parameter and buffer under its
// reference name (nested submodules decoder_layers.0.…), so weights are module attributes, not graph
// constants; the traced graph becomes the module's `forward` (what Python's torch.jit.trace does through
// _create_method_from_trace). The trace runs on the CPU, i.e. through the ATen reference of the sampling
// kernel: the module contains only ATen ops. For a CUDA export the device constants of the graph are then
// retargeted and the weights moved.
//
// Contract of the exported forward (all fixed at export time: batch B, T frames, V views, input size H x W,
// stamps, temporal mask, F forecast steps, voxelisation thresholds):
//   forward(images (B, T*V, 3, H, W) float32, ego2img (B, T*V, 4, 4) float32, ego_state (B, 21) float32)
//     -> (occupancy (B, F+1, 200, 200, 16) uint8, trajectory (B, F, 2) float32)
// and, with ExportOptions::points_method, the same path without voxelisation:
//   forward_points(images, ego2img, ego_state) -> (logits_0 (B, N_0, R, 17), points_0 (B, N_0, R, 3),
//       logits_1, points_1, .., logits_F, points_F (B, M_k, R, .), trajectory (B, F, 2))
//   points normalised w.r.t. pc_range in the ego frame of frame k (docs/model.md §9 input).
// See input_contract_json() and docs/deploy.md for frames, order and normalisation. The JSON is stored as the
// string attribute `contract_json` and as the extra file `extra/contract.json` of the archive; further
// attributes: input_shapes (List[List[int]]), query_stamps (N,) int64, config_hash, config_yaml.
#pragma once
#include <torch/script.h>

#include <string>

#include "config/config.h"
#include "deploy/inference_path.h"
#include "models/sparse_world.h"

namespace sw {

struct ExportOptions {
  int64_t batch = 1;                  ///< B baked into the trace
  torch::Device device = torch::kCPU; ///< device the exported module runs on (trace is always on the CPU)
  std::string checkpoint;             ///< recorded in the metadata
  bool points_method = true;          ///< also trace `forward_points` (below), e.g. for ONNX / TensorRT
};

/// Input/output contract and provenance (config hash, stamps, versions) as a JSON document.
std::string input_contract_json(const Config& cfg, const InferenceSettings& s, const ExportOptions& o);

/// Example inputs of the right shapes for tracing and tests: {images, ego2img, ego_state} on the CPU, random
/// images, ring-of-cameras projections (every view sees part of the range), ego state with a forward speed.
std::vector<torch::Tensor> example_inputs(const Config& cfg, int64_t batch, uint64_t seed);

/// Trace `model` (any device; it is moved to the CPU for tracing and moved back) and build the module.
torch::jit::Module export_torchscript(SparseWorld& model, const Config& cfg, const ExportOptions& o);

/// Save with the contract as extra file. Throws sw::Error naming the path.
void save_exported(torch::jit::Module& module, const std::string& path);

/// Replace every Device constant of `graph` by `device` and move every tensor constant there (also inside
/// sub-blocks). Returns the number of constants changed.
int64_t retarget_graph_device(torch::jit::Graph& graph, const torch::Device& device);

}  // namespace sw
