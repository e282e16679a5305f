#include "deploy/torchscript_export.h"

#include <spdlog/spdlog.h>
#include <torch/csrc/jit/frontend/tracer.h>
#include <torch/csrc/jit/ir/ir.h>
#include <torch/csrc/jit/passes/dead_code_elimination.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <sstream>

#include "core/error.h"
#include "io/json_writer.h"
#include "core/version.h"
#include "core/torch_compat.h"

namespace sw {

namespace {

namespace jit = torch::jit;

/// A valid TorchScript class-name atom from a C++ module name ("sw::DecoderLayerImpl" -> "DecoderLayer").
std::string class_atom(const std::string& cpp_name) {
  std::string n = cpp_name.substr(cpp_name.rfind(':') == std::string::npos ? 0 : cpp_name.rfind(':') + 1);
  if (n.size() > 4 && n.compare(n.size() - 4, 4, "Impl") == 0) n.resize(n.size() - 4);
  std::string o;
  for (char c : n) o += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  if (o.empty() || std::isdigit(static_cast<unsigned char>(o[0]))) o = "M" + o;
  return o;
}

/// A torch::jit::Module mirroring `m`: the same tensors (same TensorImpl, so the tracer maps them to
/// attribute reads) under the same names, one submodule per child.
jit::Module mirror(const torch::nn::Module& m, const std::shared_ptr<jit::CompilationUnit>& cu) {
  jit::Module jm(c10::QualifiedName("__torch__.sparseworld." + class_atom(m.name())), cu, /*shouldMangle=*/true);
  for (const auto& p : m.named_parameters(/*recurse=*/false)) jm.register_parameter(p.key(), p.value(), false);
  for (const auto& b : m.named_buffers(/*recurse=*/false)) jm.register_buffer(b.key(), b.value());
  for (const auto& c : m.named_children()) jm.register_module(c.key(), mirror(*c.value(), cu));
  return jm;
}

/// Give the module its own copies of every tensor (so moving it does not move the eager model).
void own_tensors(jit::Module& jm) {
  torch::NoGradGuard ng;
  for (auto sub : jm.modules()) {
    std::vector<std::pair<std::string, torch::Tensor>> slots;
    for (const auto& p : sub.named_parameters(/*recurse=*/false)) slots.emplace_back(p.name, p.value);
    for (const auto& b : sub.named_buffers(/*recurse=*/false)) slots.emplace_back(b.name, b.value);
    for (auto& [name, t] : slots) {
      auto copy = t.clone();
      copy.set_requires_grad(t.requires_grad());
      sub._ivalue()->setAttr(name, copy);
    }
  }
}

void collect_constants(jit::Block* block, std::vector<jit::Node*>& out) {
  for (jit::Node* n : block->nodes()) {
    if (n->kind() == c10::prim::Constant) out.push_back(n);
    for (jit::Block* b : n->blocks()) collect_constants(b, out);
  }
}

torch::Tensor ego2img_ring(int64_t t_frames, int64_t views, int64_t h, int64_t w) {
  // pinhole cameras spread in yaw, 90 degree horizontal FOV, 1.5 m high; frame t displaced 2 t metres back
  std::vector<torch::Tensor> mats;
  for (int64_t t = 0; t < t_frames; ++t) {
    for (int64_t v = 0; v < views; ++v) {
      const double psi = 2.0 * M_PI * static_cast<double>(v) / static_cast<double>(views), dx = -2.0 * t;
      const double fx = w / 2.0, cx = w / 2.0, cy = h / 2.0, s = std::sin(psi), c = std::cos(psi);
      auto k = torch::tensor({fx, 0.0, cx, 0.0, 0.0, fx, cy, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0},
                             torch::kFloat64)
                   .view({4, 4});
      auto e = torch::tensor({s, -c, 0.0, -s * dx, 0.0, 0.0, -1.0, 1.5, c, s, 0.0, -c * dx, 0.0, 0.0, 0.0, 1.0},
                             torch::kFloat64)
                   .view({4, 4});
      mats.push_back(torch::matmul(k, e).to(torch::kFloat32));
    }
  }
  return torch::stack(mats);
}

}  // namespace

std::string input_contract_json(const Config& cfg, const InferenceSettings& s, const ExportOptions& o) {
  const auto& m = cfg.model;
  const int64_t b = o.batch, tv = m.num_frames * m.num_views, h = cfg.data.input_size[0], w_px = cfg.data.input_size[1];
  const int64_t f = m.num_future_frames();
  const auto dims = s.vox.grid_dims();
  std::vector<int64_t> stamps(s.stamps.data_ptr<int64_t>(), s.stamps.data_ptr<int64_t>() + s.stamps.numel());
  using Layout = json::Writer::Layout;
  json::Writer w;
  auto ints = [&w](const std::vector<int64_t>& v) -> json::Writer& {
    w.begin_array();
    for (const int64_t x : v) w.value(x);
    return w.end_array();
  };
  auto reals = [&w](const std::vector<double>& v) -> json::Writer& {
    w.begin_array();
    for (const double x : v) w.number(x, 9);
    return w.end_array();
  };
  w.begin_object().member("format", "sparseworld-torchscript/1");
  w.key("inputs").begin_array(Layout::kBlock);
  w.begin_object(Layout::kInline).member("name", "images").key("shape");
  ints({b, tv, 3, h, w_px}).member("dtype", "float32");
  w.member("layout", "frame-major: index t*V + v, t = 0 current key frame, t = 1.. previous key frames; cameras "
                     "CAM_FRONT, CAM_FRONT_RIGHT, CAM_FRONT_LEFT, CAM_BACK, CAM_BACK_LEFT, CAM_BACK_RIGHT");
  w.member("normalisation", "RGB channel order, (x - [123.675, 116.28, 103.53]) / [58.395, 57.12, 57.375] on "
                            "0..255 values, after the test transform: resize by r = max(H / H_src, W / W_src), bottom "
                            "crop, horizontally centred (src/data/image.h)");
  w.end_object().begin_object(Layout::kInline).member("name", "ego2img").key("shape");
  ints({b, tv, 4, 4}).member("dtype", "float32");
  w.member("meaning", "current ego frame (x forward, y left, z up; metres, homogeneous) -> pixels (u*d, v*d, d, 1) of "
                      "the network-input image, i.e. IDA * K4 * inv(ego2global_cam * cam2ego) * ego2global_lidar(current)");
  w.end_object().begin_object(Layout::kInline).member("name", "ego_state").key("shape");
  ints({b, m.ego_state_dim}).member("dtype", "float32");
  w.member("meaning", "[a(3), cmd(3), v(3), x1..x4(12)]: acceleration, one-hot command [RIGHT, LEFT, STRAIGHT], "
                      "velocity, past LiDAR origins; current LiDAR frame, m, s");
  w.end_object().end_array();
  w.key("outputs").begin_array(Layout::kBlock);
  w.begin_object(Layout::kInline).member("name", "occupancy").key("shape");
  ints({b, f + 1, dims[0], dims[1], dims[2]}).member("dtype", "uint8");
  w.member("meaning", "Occ3D semantic labels 0..16, 17 = free; axes [x, y, z]; index k = 0 current frame, k >= 1 "
                      "forecast of key frame c+k (0.5 s steps) in that frame's own ego frame");
  w.end_object().begin_object(Layout::kInline).member("name", "trajectory").key("shape");
  ints({b, f, 2}).member("dtype", "float32");
  std::ostringstream horizon;
  horizon << 0.5 * static_cast<double>(f);
  w.member("meaning", "cumulative planned waypoints at +0.5 .. +" + horizon.str() +
                          " s, current LiDAR frame (x right, y forward), metres");
  w.end_object().end_array();
  w.key("fixed").begin_object(Layout::kInline).member("batch", b).member("num_frames", m.num_frames);
  w.member("num_views", m.num_views).key("input_size");
  ints({h, w_px}).member("forecast_steps", s.forecast_steps).member("temporal_mask", s.temporal_mask && m.temporal_mask);
  w.key("pc_range");
  reals(std::vector<double>(s.vox.pc_range.begin(), s.vox.pc_range.end())).key("voxel_size").number(s.vox.voxel_size, 6);
  w.key("score_thr");
  reals(s.vox.score_thr).key("ctr_dist_thr").number(s.vox.ctr_dist_thr, 6).key("spread_thr").number(s.vox.spread_thr, 6);
  w.member("padding", s.vox.padding).member("device", o.device.str()).end_object();
  w.key("query_stamps");
  ints(stamps).member("config_hash", config_hash(cfg)).member("checkpoint", o.checkpoint);
  w.member("libtorch", compat::torch_version()).member("sparseworld", sw::version());
  return w.end_object().str();
}

std::vector<torch::Tensor> example_inputs(const Config& cfg, int64_t batch, uint64_t seed) {
  const auto& m = cfg.model;
  const int64_t h = cfg.data.input_size[0], w = cfg.data.input_size[1];
  auto gen = at::detail::createCPUGenerator(seed);
  auto images = at::randn({batch, m.num_frames * m.num_views, 3, h, w}, gen, torch::kFloat32);
  auto ego2img = ego2img_ring(m.num_frames, m.num_views, h, w).unsqueeze(0).expand({batch, -1, 4, 4}).contiguous();
  auto ego_state = torch::zeros({batch, m.ego_state_dim});
  if (m.ego_state_dim >= 9) ego_state.select(1, 7).fill_(5.0);  // 5 m/s forward (LiDAR y)
  return {images, ego2img, ego_state};
}

int64_t retarget_graph_device(jit::Graph& graph, const torch::Device& device) {
  std::vector<jit::Node*> nodes;
  collect_constants(graph.block(), nodes);
  int64_t changed = 0;
  for (jit::Node* n : nodes) {
    if (n->outputs().size() != 1) continue;
    jit::Value* out = n->output();
    const auto iv = jit::toIValue(out);
    if (!iv) continue;
    c10::optional<c10::IValue> replacement;
    if (iv->isDevice() && iv->toDevice() != device) replacement = c10::IValue(device);
    if (iv->isTensor() && iv->toTensor().defined() && iv->toTensor().device() != device)
      replacement = c10::IValue(iv->toTensor().to(device));
    if (!replacement) continue;
    jit::WithInsertPoint guard(n);
    jit::Value* v = graph.insertConstant(*replacement);
    v->copyMetadata(out);
    out->replaceAllUsesWith(v);
    n->destroy();
    ++changed;
  }
  return changed;
}

torch::jit::Module export_torchscript(SparseWorld& model, const Config& cfg, const ExportOptions& o) {
  SW_CHECK(o.batch >= 1, "export: batch must be >= 1, got ", o.batch);
  const torch::Device model_device = model->parameters().front().device();
  const bool was_training = model->is_training();
  model->to(torch::kCPU);
  model->eval();
  const InferenceSettings settings = inference_settings(model, cfg);

  auto cu = std::make_shared<jit::CompilationUnit>();
  jit::Module jm(c10::QualifiedName("__torch__.sparseworld.SparseWorldInference"), cu, /*shouldMangle=*/false);
  for (const auto& p : model->named_parameters(false)) jm.register_parameter(p.key(), p.value(), false);
  for (const auto& b : model->named_buffers(false)) jm.register_buffer(b.key(), b.value());
  for (const auto& c : model->named_children()) jm.register_module(c.key(), mirror(*c.value(), cu));

  const auto inputs = example_inputs(cfg, o.batch, 1234);
  // one traced graph per method, against the same attribute-holding module
  auto add_method = [&](const std::string& name, const std::function<jit::Stack(jit::Stack)>& fn) {
    jit::Stack stack;
    for (const auto& t : inputs) stack.emplace_back(t);
    std::shared_ptr<jit::Graph> graph;
    {
      torch::NoGradGuard ng;
      auto traced = jit::tracer::trace(
          std::move(stack), fn, [](const torch::autograd::Variable&) { return std::string(); }, /*strict=*/false,
          /*force_outplace=*/false, &jm, {"images", "ego2img", "ego_state"});
      graph = traced.first->graph;
    }
    jit::EliminateDeadCode(graph);
    if (o.device != torch::kCPU) {
      const int64_t n = retarget_graph_device(*graph, o.device);
      spdlog::info("export: {}: retargeted {} graph constants to {}", name, n, o.device.str());
    }
    auto* f = jm._ivalue()->compilation_unit()->create_function(c10::QualifiedName(*jm.type()->name(), name), graph);
    jm.type()->addMethod(f);
  };
  add_method("forward", [&](jit::Stack in) -> jit::Stack {
    auto r = run_inference(model, in[0].toTensor(), in[1].toTensor(), in[2].toTensor(), settings, /*traceable=*/true);
    return {c10::ivalue::Tuple::create({r.occupancy, r.trajectory})};
  });
  if (o.points_method) {
    add_method("forward_points", [&](jit::Stack in) -> jit::Stack {
      SparseWorldInputs si;
      si.images = in[0].toTensor();
      si.ego2img = in[1].toTensor();
      si.ego_state = in[2].toTensor();
      si.stamps = settings.stamps;
      si.temporal_mask = settings.temporal_mask;
      si.forecast_steps = settings.forecast_steps;
      auto out = model->forward(si);
      const auto rows = torch::nonzero(settings.stamps == 0).reshape({-1});
      std::vector<c10::IValue> v{out.layer_logits.back().index_select(1, rows),
                                 out.layer_points.back().index_select(1, rows)};
      for (const auto& f : out.forecasts) {
        v.emplace_back(f.logits);
        v.emplace_back(f.points);
      }
      v.emplace_back(torch::cumsum(out.traj, 1));
      return {c10::ivalue::Tuple::create(std::move(v))};
    });
  }
  own_tensors(jm);
  jm.eval();
  jm.to(o.device);
  const std::string contract = input_contract_json(cfg, settings, o);
  jm.register_attribute("contract_json", c10::StringType::get(), contract);
  jm.register_attribute("config_hash", c10::StringType::get(), config_hash(cfg));
  jm.register_attribute("config_yaml", c10::StringType::get(), to_yaml(cfg));
  jm.register_attribute("query_stamps", c10::TensorType::get(), settings.stamps.clone());
  c10::List<c10::List<int64_t>> shapes;
  for (const auto& t : inputs) shapes.push_back(c10::List<int64_t>(t.sizes().vec()));
  jm.register_attribute("input_shapes", c10::ListType::create(c10::ListType::ofInts()), shapes);

  model->to(model_device);
  if (was_training) model->train();
  return jm;
}

void save_exported(torch::jit::Module& module, const std::string& path) {
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
  torch::jit::ExtraFilesMap extra{{"contract.json", module.attr("contract_json").toStringRef()}};
  try {
    module.save(path, extra);
  } catch (const c10::Error& e) {
    SW_THROW(Error, "export: cannot write ", path, ": ", e.what_without_backtrace());
  }
}

}  // namespace sw
