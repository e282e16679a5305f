// TorchScript export: the traced module equals the eager inference path (labels exactly, trajectory < 1e-4),
// on other inputs than the ones it was traced with, after save/load, from Python, and weights are attributes.
#include "deploy/torchscript_export.h"

#include <torch/csrc/jit/ir/ir.h>
#include <torch/script.h>

#include <fstream>

#include "deploy/inference_path.h"
#include "deploy_test_util.h"
#include "test_util.h"
#include "io/checkpoint_file.h"

namespace sw {
namespace {

std::pair<torch::Tensor, torch::Tensor> run_module(torch::jit::Module& m, const std::vector<torch::Tensor>& in) {
  torch::NoGradGuard ng;
  auto out = m.forward({in[0], in[1], in[2]}).toTuple();
  return {out->elements()[0].toTensor(), out->elements()[1].toTensor()};
}

InferenceResult run_eager(test::Exported& e, const std::vector<torch::Tensor>& in) {
  torch::NoGradGuard ng;
  return run_inference(e.model, in[0], in[1], in[2], inference_settings(e.model, e.cfg));
}

TEST(Export, TracedModuleEqualsEagerPath) {
  auto& e = test::exported();
  std::vector<torch::Tensor> grids;
  for (uint64_t seed : {1234u, 99u}) {  // 1234 = the tracing inputs; 99 = other images (nothing baked in)
    auto in = example_inputs(e.cfg, 1, seed);
    auto ref = run_eager(e, in);
    auto [occ, traj] = run_module(e.module, in);
    ASSERT_EQ(occ.sizes(), (std::vector<int64_t>{1, 7, 100, 100, 8}));
    ASSERT_EQ(occ.scalar_type(), torch::kUInt8);
    ASSERT_EQ(traj.sizes(), (std::vector<int64_t>{1, 6, 2}));
    // the grids are not trivially all free: voxels of the current frame and of the last forecast are occupied
    EXPECT_GT((ref.occupancy[0][0] != 17).sum().item<int64_t>(), 10);
    EXPECT_GT((ref.occupancy[0][6] != 17).sum().item<int64_t>(), 10);
    EXPECT_EQ((occ != ref.occupancy).sum().item<int64_t>(), 0) << "seed " << seed;
    EXPECT_LT((traj - ref.trajectory).abs().max().item<double>(), 1e-4) << "seed " << seed;
    EXPECT_GT(traj.abs().max().item<double>(), 1e-3);
    grids.push_back(occ);
  }
  // different images change the outputs (the images are a real input, not a constant)
  EXPECT_GT((grids[0] != grids[1]).sum().item<int64_t>(), 0);
}

TEST(Export, EgoStateAndProjectionAreInputs) {
  auto& e = test::exported();
  auto in = example_inputs(e.cfg, 1, 5);
  in[2] = in[2].clone();
  in[2].select(1, 7).fill_(12.0);            // faster ego
  in[1] = in[1].clone();
  in[1].narrow(1, 0, 6).mul_(1.05);          // other intrinsics for the current frame
  auto ref = run_eager(e, in);
  auto [occ, traj] = run_module(e.module, in);
  EXPECT_EQ((occ != ref.occupancy).sum().item<int64_t>(), 0);
  EXPECT_LT((traj - ref.trajectory).abs().max().item<double>(), 1e-4);
  auto base = run_module(e.module, example_inputs(e.cfg, 1, 5));
  EXPECT_GT((traj - base.second).abs().max().item<double>(), 1e-6);
}

TEST(Export, SaveLoadKeepsOutputsWeightsAndContract) {
  auto& e = test::exported();
  test::TempDir dir;
  const std::string path = dir / "model.pt";
  save_exported(e.module, path);
  torch::jit::ExtraFilesMap extra{{"contract.json", ""}};
  auto loaded = torch::jit::load(path, torch::kCPU, extra);
  loaded.eval();
  // weights are attributes under the reference names, not constants
  std::vector<std::string> names;
  for (const auto& p : loaded.named_parameters()) names.push_back(p.name);
  std::vector<std::string> want;
  for (const auto& p : e.model->named_parameters()) want.push_back(p.key());
  std::sort(names.begin(), names.end());
  std::sort(want.begin(), want.end());
  EXPECT_EQ(names, want);
  int64_t buffers = 0;
  for (const auto& b : loaded.named_buffers()) {
    (void)b;
    ++buffers;
  }
  EXPECT_EQ(buffers, static_cast<int64_t>(e.model->named_buffers().size()));
  int64_t const_elems = 0;
  auto graph = loaded.get_method("forward").graph();
  for (auto* n : graph->nodes())
    if (n->kind() == c10::prim::Constant && n->output()->type()->kind() == c10::TypeKind::TensorType)
      const_elems += torch::jit::toIValue(n->output())->toTensor().numel();
  // only small constants (stamps, thresholds, index lists); the weights alone have ~1e7 elements
  EXPECT_LT(const_elems, 20000);
  for (auto* n : graph->nodes()) EXPECT_NE(n->kind().toQualString(), std::string("prim::PythonOp"));

  // metadata: extra file and attribute agree, and name the inputs
  const std::string contract = extra["contract.json"];
  EXPECT_EQ(contract, loaded.attr("contract_json").toStringRef());
  EXPECT_NE(contract.find("\"name\": \"images\", \"shape\": [1, 18, 3, 32, 64]"), std::string::npos) << contract;
  EXPECT_NE(contract.find("\"occupancy\", \"shape\": [1, 7, 100, 100, 8]"), std::string::npos);
  EXPECT_EQ(loaded.attr("config_hash").toStringRef(), config_hash(e.cfg));
  EXPECT_TRUE(torch::equal(loaded.attr("query_stamps").toTensor(), inference_settings(e.model, e.cfg).stamps));

  auto in = example_inputs(e.cfg, 1, 77);
  auto ref = run_eager(e, in);
  auto [occ, traj] = run_module(loaded, in);
  EXPECT_EQ((occ != ref.occupancy).sum().item<int64_t>(), 0);
  EXPECT_LT((traj - ref.trajectory).abs().max().item<double>(), 1e-4);
}

TEST(Export, ExportingLeavesTheEagerModelAlone) {
  Config cfg = test::deploy_config();
  SparseWorld m = test::deploy_model(cfg, 11);
  m->train();
  std::vector<torch::Tensor> before;
  for (auto& p : m->parameters()) before.push_back(p.clone());
  auto jm = export_torchscript(m, cfg, {});
  EXPECT_TRUE(m->is_training());
  auto params = m->parameters();
  for (size_t i = 0; i < params.size(); ++i) ASSERT_TRUE(torch::equal(params[i], before[i]));
  // the module has its own copies: changing the module's weights does not touch the model
  for (auto p : jm.parameters()) p.data().zero_();
  for (size_t i = 0; i < params.size(); ++i) ASSERT_TRUE(torch::equal(params[i], before[i]));
}

TEST(Export, RetargetMovesDeviceAndTensorConstants) {
  auto g = std::make_shared<torch::jit::Graph>();
  auto* x = g->addInput("x");
  auto* c = g->insertConstant(torch::ones({3}));
  auto* d = g->insertConstant(c10::IValue(torch::Device(torch::kCPU)));
  auto* k = g->insertConstant(c10::IValue(int64_t{2}));
  g->registerOutput(x);
  g->registerOutput(c);
  g->registerOutput(d);
  g->registerOutput(k);
  const int64_t changed = retarget_graph_device(*g, torch::Device("meta"));
  EXPECT_EQ(changed, 2);
  int devices = 0;
  for (auto* n : g->nodes()) {
    if (n->kind() != c10::prim::Constant) continue;
    auto iv = torch::jit::toIValue(n->output());
    if (iv && iv->isDevice()) {
      EXPECT_EQ(iv->toDevice(), torch::Device("meta"));
      ++devices;
    }
    if (iv && iv->isTensor()) EXPECT_TRUE(iv->toTensor().is_meta());
  }
  EXPECT_EQ(devices, 1);
  EXPECT_EQ(retarget_graph_device(*g, torch::Device("meta")), 0);
}

TEST(Export, CudaModuleMatchesCpu) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device";
  auto& e = test::exported();
  ExportOptions o;
  o.device = torch::kCUDA;
  auto jm = export_torchscript(e.model, e.cfg, o);
  EXPECT_TRUE(e.model->parameters().front().device().is_cpu());
  auto in = example_inputs(e.cfg, 1, 42);
  auto ref = run_eager(e, in);
  std::vector<torch::Tensor> cin;
  for (auto& t : in) cin.push_back(t.cuda());
  auto [occ, traj] = run_module(jm, cin);
  ASSERT_TRUE(occ.is_cuda());
  const double agree = (occ.cpu() == ref.occupancy).to(torch::kDouble).mean().item<double>();
  EXPECT_GT(agree, 0.999);  // float32 reductions on the GPU may move a few threshold decisions
  EXPECT_LT((traj.cpu() - ref.trajectory).abs().max().item<double>(), 1e-3);
}

TEST(Export, PythonLoadsTheModuleAndGetsTheSameOutputs) {
  const std::string py = test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no Python with torch (" << SW_PYTHON << ")";
  auto& e = test::exported();
  test::TempDir dir;
  save_exported(e.module, dir / "model.pt");
  auto in = example_inputs(e.cfg, 1, 31);
  auto ref = run_eager(e, in);
  c10::Dict<std::string, torch::Tensor> io;
  io.insert("images", in[0]);
  io.insert("ego2img", in[1]);
  io.insert("ego_state", in[2]);
  io.insert("occupancy", ref.occupancy);
  io.insert("trajectory", ref.trajectory);
  const auto bytes = torch::pickle_save(c10::IValue(io));
  std::ofstream(dir / "io.pt", std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  auto r = test::run(py + " " + std::string(SW_SOURCE_DIR) + "/tests/python/check_exported.py " + (dir / "model.pt") +
                     " " + (dir / "io.pt"));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("labels_differing 0"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace sw

namespace sw {
namespace {

TEST(Export, TraceableVoxelisationEqualsTheEvaluatorsFunction) {
  torch::manual_seed(3);
  VoxelizeOptions o;
  o.voxel_size = 0.8;  // 100 x 100 x 8: fast; the steps do not depend on the grid size
  auto logits = torch::randn({300, 8, 17}) * 3.0 - 1.0;
  auto pts = torch::rand({300, 1, 3}) + torch::randn({300, 8, 3}) * 0.02;
  auto thr = threshold_tensor(o, torch::kCPU);
  for (bool pad : {true, false}) {
    o.padding = pad;
    auto a = voxelize_occupancy(logits, pts, o), b = voxelize_traceable(logits, pts, o, thr);
    EXPECT_GT((a != 17).sum().item<int64_t>(), 100);
    EXPECT_TRUE(torch::equal(a, b)) << "padding " << pad;
  }
}

}  // namespace
}  // namespace sw

namespace sw {
namespace {

TEST(Export, PointsMethodGivesTheVoxeliserInputs) {
  auto& e = test::exported();
  auto in = example_inputs(e.cfg, 1, 8);
  const auto s = inference_settings(e.model, e.cfg);
  torch::NoGradGuard ng;
  SparseWorldInputs si;
  si.images = in[0];
  si.ego2img = in[1];
  si.ego_state = in[2];
  si.stamps = s.stamps;
  si.temporal_mask = true;
  si.forecast_steps = s.forecast_steps;
  auto ref = e.model->forward(si);
  auto out = e.module.get_method("forward_points")({in[0], in[1], in[2]}).toTuple()->elements();
  ASSERT_EQ(out.size(), 2u * 7u + 1u);
  const auto rows = torch::nonzero(s.stamps == 0).reshape({-1});
  EXPECT_LT((out[0].toTensor() - ref.layer_logits.back().index_select(1, rows)).abs().max().item<double>(), 1e-4);
  EXPECT_LT((out[1].toTensor() - ref.layer_points.back().index_select(1, rows)).abs().max().item<double>(), 1e-4);
  for (int64_t k = 1; k <= 6; ++k) {
    const auto& f = ref.forecasts[static_cast<size_t>(k - 1)];
    EXPECT_LT((out[2 * k].toTensor() - f.logits).abs().max().item<double>(), 1e-4) << k;
    EXPECT_LT((out[2 * k + 1].toTensor() - f.points).abs().max().item<double>(), 1e-4) << k;
  }
  // voxelising the method's outputs gives the forward's grids
  auto [occ, traj] = run_module(e.module, in);
  for (int64_t k = 0; k <= 6; ++k) {
    auto g = voxelize_occupancy(out[2 * k].toTensor()[0], out[2 * k + 1].toTensor()[0], s.vox);
    EXPECT_TRUE(torch::equal(g, occ[0][k])) << k;
  }
  EXPECT_LT((out[14].toTensor() - traj).abs().max().item<double>(), 1e-5);
}

}  // namespace
}  // namespace sw
