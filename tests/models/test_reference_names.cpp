// Reference checkpoint compatibility (reference-state-dict.{md,tsv}): names, shapes, parameter count.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "model_test_util.h"
#include "test_util.h"
#include "models/reference_names.h"
#include "models/sparse_world.h"

namespace {

using namespace sw;

struct TsvRow {
  std::vector<int64_t> shape;
  std::string kind;
};

std::string tsv_path() {
  const char* env = std::getenv("SW_SHARED_DIR");
  return (std::filesystem::path(env ? env : SW_TEST_SHARED_DIR) / "docs" / "reference-state-dict.tsv").string();
}

std::map<std::string, TsvRow> read_tsv(const std::string& path) {
  std::map<std::string, TsvRow> rows;
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty()) continue;
    std::vector<std::string> cols;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, '\t')) cols.push_back(c);
    if (cols.size() < 3) continue;
    TsvRow r;
    std::stringstream sh(cols[1]);
    std::string d;
    while (std::getline(sh, d, ',')) r.shape.push_back(std::stoll(d));
    r.kind = cols[2];
    rows[cols[0]] = r;
  }
  return rows;
}

const SparseWorld& paper_model() {
  static SparseWorld m = [] {
    torch::manual_seed(0);
    return SparseWorld(ModelConfig{}, 256, 704);
  }();
  return m;
}

TEST(ReferenceNames, PaperConfigParameterCount) {
  int64_t n = 0, tensors = 0;
  for (const auto& p : paper_model()->parameters()) {
    n += p.numel();
    ++tensors;
  }
  EXPECT_EQ(n, 76029425);  // reference-state-dict.md section 2
  EXPECT_EQ(tensors, 514);
  EXPECT_EQ(paper_model()->buffers().size(), 164u);  // 165 minus the unused semantic_loss.weight
}

TEST(ReferenceNames, MapOneToOneOntoTheReferenceTsv) {
  const auto path = tsv_path();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is absent; skipping";
  const auto rows = read_tsv(path);
  ASSERT_EQ(rows.size(), 679u);
  std::map<std::string, bool> covered;
  for (const auto& [name, t] : named_state(*paper_model())) {
    const auto ref = to_reference_name(name);
    EXPECT_EQ(from_reference_name(ref), name);
    auto it = rows.find(ref);
    ASSERT_NE(it, rows.end()) << name << " -> " << ref << " is not a reference name";
    EXPECT_EQ(t.sizes().vec(), it->second.shape) << ref;
    const bool is_param = paper_model()->named_parameters().contains(name);
    EXPECT_EQ(it->second.kind, is_param ? "param" : "buffer") << ref;
    EXPECT_FALSE(covered[ref]) << ref << " mapped twice";
    covered[ref] = true;
  }
  for (const auto& [ref, row] : rows) {
    const bool ignored = from_reference_name(ref).empty();
    EXPECT_NE(covered.count(ref) > 0, ignored) << ref;
  }
  // dtypes of the int64 buffers
  auto bufs = paper_model()->named_buffers();
  EXPECT_EQ(bufs["num_stamps_all"].scalar_type(), torch::kLong);
  EXPECT_EQ(bufs["voxel_num"].scalar_type(), torch::kLong);
  EXPECT_EQ(bufs["img_backbone.bn1.num_batches_tracked"].scalar_type(), torch::kLong);
  EXPECT_TRUE(torch::equal(bufs["voxel_num"], torch::tensor({200, 200, 16}, torch::kLong)));
}

TEST(ReferenceNames, ImportRoundTripAndErrors) {
  auto cfg = test::tiny_config();
  auto a = test::tiny_model(cfg, 1), b = test::tiny_model(cfg, 2);
  std::map<std::string, torch::Tensor> state;
  for (auto& [name, t] : named_state(*a)) state[to_reference_name(name)] = t.clone();
  state["semantic_loss.weight"] = torch::ones({17});
  auto report = import_reference_state(*b, state);
  EXPECT_EQ(report.loaded, static_cast<int64_t>(named_state(*a).size()));
  EXPECT_TRUE(report.missing.empty());
  ASSERT_EQ(report.ignored.size(), 1u);
  auto in = test::tiny_inputs(cfg, 1);
  auto feats = test::random_feats(cfg, 1, test::kTinyH, test::kTinyW);
  torch::NoGradGuard ng;
  EXPECT_TRUE(torch::equal(a->forward_head(feats, in).traj, b->forward_head(feats, in).traj));

  auto bad = state;
  bad["plan_head.0.weight"] = torch::zeros({3, 3});
  EXPECT_THROW(import_reference_state(*b, bad), sw::DataError);
  auto unknown = state;
  unknown["pts_bbox_head.not_a_tensor"] = torch::zeros({1});
  EXPECT_THROW(import_reference_state(*b, unknown), sw::DataError);
  auto partial = state;
  partial.erase("traj_head.2.bias");
  EXPECT_EQ(import_reference_state(*b, partial).missing, std::vector<std::string>{"traj_head.2.bias"});
}

TEST(ReferenceNames, PythonConverterOutputImports) {
  const auto py = test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no Python with torch; skipping";
  auto cfg = test::tiny_config();
  auto a = test::tiny_model(cfg, 1), b = test::tiny_model(cfg, 2);
  test::TempDir dir;
  // write a mmcv-style checkpoint from Python: {'state_dict': OrderedDict(reference names), 'meta': {...}}
  std::string pycode = "import torch, collections\nsd = collections.OrderedDict()\n";
  // raw little-endian dumps of our tensors, reassembled in Python under the reference names
  for (auto& [name, t] : named_state(*a)) {
    auto c = t.contiguous().to(torch::kCPU);
    std::ofstream(dir / (name + ".bin"), std::ios::binary)
        .write(static_cast<const char*>(c.data_ptr()), static_cast<std::streamsize>(c.numel() * c.element_size()));
    std::string shape;
    for (auto s : c.sizes()) shape += std::to_string(s) + ",";
    const std::string dtype = c.scalar_type() == torch::kLong ? "torch.int64" : "torch.float32";
    pycode += "sd['" + to_reference_name(name) + "'] = torch.frombuffer(bytearray(open('" + (dir / (name + ".bin")) +
              "','rb').read()), dtype=" + dtype + ").reshape([" + shape + "]).clone()\n";
  }
  pycode += "sd['semantic_loss.weight'] = torch.ones(17)\n";
  pycode += "torch.save({'state_dict': sd, 'meta': {'epoch': 64}}, '" + (dir / "ref.pth") + "')\n";
  // run the converter's command line in the same interpreter (one torch import instead of two)
  pycode += "import runpy, sys\nsys.argv = ['convert', '" + (dir / "ref.pth") + "', '" + (dir / "ref.pt") + "']\n";
  pycode += "try:\n    runpy.run_path('" + std::string(SW_SOURCE_DIR) +
            "/scripts/convert_reference_checkpoint.py', run_name='__main__')\nexcept SystemExit as e:\n"
            "    sys.exit(e.code)\n";
  test::write_file(dir / "make.py", pycode);
  auto r = test::run(py + " " + (dir / "make.py"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("wrote " + std::to_string(named_state(*a).size() + 1) + " tensors"), std::string::npos)
      << r.output;
  auto state = read_reference_state_file(dir / "ref.pt");
  EXPECT_EQ(state.size(), named_state(*a).size() + 1);
  auto report = import_reference_state(*b, state);
  EXPECT_TRUE(report.missing.empty());
  auto in = test::tiny_inputs(cfg, 1);
  auto feats = test::random_feats(cfg, 1, test::kTinyH, test::kTinyW);
  torch::NoGradGuard ng;
  EXPECT_TRUE(
      torch::equal(a->forward_head(feats, in).forecasts[1].points, b->forward_head(feats, in).forecasts[1].points));
  EXPECT_THROW(read_reference_state_file(dir / "make.py"), sw::DataError);

  // the CLI: `sparseworld import` with the matching (tiny) config succeeds, with the paper config it fails on shapes
  if (!std::filesystem::exists(test::sw_bin())) {
    std::cout << "[   NOTE   ] " << test::sw_bin() << " is not built: the `sparseworld import` part was not run\n";
    return;
  }
  test::write_file(dir / "tiny.yaml",
                   "model:\n  embed_dims: 32\n  num_query: 16\n  num_fu_query: [4, 4]\n  num_frames: 2\n"
                   "  num_views: 2\n  num_groups: 2\n  num_points: 2\n  num_layers: 2\n  num_refines: [1, 4]\n"
                   "  num_heads: 4\n  ffn_dims: 64\n  mixing_out_points: 4\n"
                   "  backbone: {depth: 18, fpn_channels: 32, with_cp: false}\ndata:\n  input_size: [32, 88]\n");
  r = test::run(test::sw_bin() + " import --in " + (dir / "ref.pt") + " --out " + (dir / "ckpt.pt") + " --config " +
                (dir / "tiny.yaml"));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "ckpt.pt"));
  EXPECT_NE(r.output.find(std::to_string(named_state(*a).size()) + " tensors loaded"), std::string::npos) << r.output;
  r = test::run(test::sw_bin() + " import --in " + (dir / "ref.pt") + " --out " + (dir / "bad.pt"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("shape"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.pt"));
}

}  // namespace
