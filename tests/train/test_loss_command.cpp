// `sparseworld loss`: every loss term of one training forward on a saved batch (src/cli/cmd_loss.cpp).
#include <gtest/gtest.h>
#include <torch/serialize.h>
#include <torch/torch.h>

#include <fstream>

#include "config/config.h"
#include "io/json.h"
#include "models/sparse_world.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train_fixtures.h"

namespace {

namespace fs = std::filesystem;
using sw::test::run;

struct LossFixture {
  std::string dir, ckpt, cli_config;
  sw::Config cfg;
};

std::string tiny_yaml() { return std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml"; }

std::string set_args(const std::vector<std::string>& o) {
  std::string s;
  for (const auto& x : o) s += " --set '" + x + "'";
  return s;
}

const LossFixture& fixture() {
  static LossFixture f = [] {
    LossFixture x;
    x.dir = (fs::temp_directory_path() / ("sw_loss_cmd_" + std::to_string(::getpid()))).string();
    fs::create_directories(x.dir);
    const auto o = sw::test::micro_model_overrides();
    x.cfg = sw::load_config({tiny_yaml()}, o);
    x.cli_config = " --config " + tiny_yaml() + set_args(o);
    torch::manual_seed(3);
    sw::SparseWorld model(x.cfg.model, 32, 64);
    sw::CheckpointWriter w;
    w.put_module("model/", *model);
    x.ckpt = x.dir + "/model.pt";
    w.commit(x.ckpt);
    return x;
  }();
  return f;
}

/// One sample: random images, a fixed projection, a road plane with a box in every frame, still ego.
std::map<std::string, torch::Tensor> make_batch(const sw::Config& c, const torch::Tensor& traj) {
  const int64_t T = c.model.num_frames, F = c.model.num_future_frames();
  torch::manual_seed(5);
  std::map<std::string, torch::Tensor> b;
  b["images"] = torch::randn({1, T * 6, 3, 32, 64});
  auto proj = torch::eye(4).clone();
  proj[0][0] = 20;
  proj[1][1] = 20;
  proj[0][3] = 32;
  proj[1][3] = 16;
  b["ego2img"] = proj.repeat({1, T * 6, 1, 1}).contiguous();
  b["ego_state"] = torch::zeros({1, 21});
  auto occ = torch::full({1, F + 1, 200, 200, 16}, 17, torch::kUInt8);
  occ.slice(2, 90, 110).slice(3, 90, 110).select(4, 2).fill_(11);
  occ.slice(2, 104, 108).slice(3, 96, 100).slice(4, 3, 6).fill_(4);
  b["occ"] = occ;
  b["fut2cur"] = torch::eye(4).repeat({1, F, 1, 1}).contiguous();
  b["traj"] = traj.view({1, F, 2}).contiguous();
  return b;
}

std::string save_batch(const std::map<std::string, torch::Tensor>& b, const std::string& name) {
  c10::Dict<std::string, torch::Tensor> d;
  for (const auto& [k, v] : b) d.insert(k, v);
  const std::vector<char> bytes = torch::pickle_save(d);
  const std::string path = fixture().dir + "/" + name;
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

struct LossRun {
  int code;
  std::string output;
  std::map<std::string, double> terms;
  double total = 0;
  std::vector<int64_t> stamps;
  int64_t added = 0;
};

LossRun run_loss(const std::string& batch, int64_t epoch, const std::string& extra = "") {
  const auto& f = fixture();
  const std::string json = batch + ".e" + std::to_string(epoch) + ".json";
  fs::remove(json);
  LossRun r;
  auto res = run(sw::test::sw_bin() + " loss" + f.cli_config + " --checkpoint " + f.ckpt + " --batch " + batch +
                 " --epoch " + std::to_string(epoch) + " --json " + json + extra);
  r.code = res.code;
  r.output = res.output;
  if (res.code != 0) return r;
  const auto doc = sw::json::Document::from_file(json);
  for (const auto& [k, v] : doc.root().find("terms")->members) r.terms[std::string(k)] = v.number;
  r.total = doc.root().find("total")->number;
  for (const auto& s : doc.root().find("stamps")->items) r.stamps.push_back(static_cast<int64_t>(s.number));
  for (const auto& row : doc.root().find("tass_counts_added")->items)
    for (const auto& v : row.items) r.added += static_cast<int64_t>(v.number);
  return r;
}

TEST(LossCommand, PretrainingTermsUnderReferenceNamesAndTheirSum) {
  SW_REQUIRE_CLI();
  const auto& f = fixture();
  const int64_t F = f.cfg.model.num_future_frames();
  const auto batch = save_batch(make_batch(f.cfg, torch::zeros({F, 2})), "pre.pt");
  const LossRun r = run_loss(batch, 1);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* k : {"init_loss_pts", "d0.loss_cls", "d0.loss_pts", "d1.loss_cls", "d1.loss_pts", "loss_traj_1s"})
    EXPECT_TRUE(r.terms.count(k)) << k << " missing:\n" << r.output;
  EXPECT_FALSE(r.terms.count("init.loss_pts"));
  double sum = 0;
  for (const auto& [k, v] : r.terms) {
    sum += v;
    if (k.rfind("fu", 0) == 0) EXPECT_EQ(v, 0.0) << k << ": forecast terms are weighted 0 in pretraining";
  }
  EXPECT_NEAR(r.total, sum, 1e-6 * std::abs(sum));
  // pretraining updates M from the init points and the decoder layers: at least one match per query
  EXPECT_GE(r.added, f.cfg.model.total_queries());
  // the checkpoint's M (ones) gives the index-ordered schedule: the first num_query queries current
  ASSERT_EQ(static_cast<int64_t>(r.stamps.size()), f.cfg.model.total_queries());
  for (int64_t q = 0; q < f.cfg.model.num_query; ++q) EXPECT_EQ(r.stamps[static_cast<size_t>(q)], 0);
}

TEST(LossCommand, TrajectoryTermIsTheSquaredErrorOfTheGivenWaypoints) {
  // L(tau) = w * sum_d (pred_d - tau_d)^2 for step 1, so L(tau + e) + L(tau - e) - 2 L(tau) = 2 w |e|^2 whatever the
  // prediction is: a hand-computed identity on three runs of the same weights and images
  SW_REQUIRE_CLI();
  const auto& f = fixture();
  const int64_t F = f.cfg.model.num_future_frames();
  auto tau = torch::zeros({F, 2});
  tau[0][0] = 0.3;
  tau[0][1] = 2.0;
  auto plus = tau.clone(), minus = tau.clone();
  plus[0][0] += 1.5;
  minus[0][0] -= 1.5;
  const auto r0 = run_loss(save_batch(make_batch(f.cfg, tau), "t0.pt"), 1);
  const auto rp = run_loss(save_batch(make_batch(f.cfg, plus), "tp.pt"), 1);
  const auto rm = run_loss(save_batch(make_batch(f.cfg, minus), "tm.pt"), 1);
  ASSERT_EQ(r0.code, 0) << r0.output;
  ASSERT_EQ(rp.code, 0) << rp.output;
  ASSERT_EQ(rm.code, 0) << rm.output;
  const double w = f.cfg.train.loss.traj_weight;
  EXPECT_NEAR(rp.terms.at("loss_traj_1s") + rm.terms.at("loss_traj_1s") - 2 * r0.terms.at("loss_traj_1s"),
              2 * w * 1.5 * 1.5, 1e-4 * w);
  // the other terms do not depend on the planning GT in pretraining
  EXPECT_DOUBLE_EQ(rp.terms.at("d1.loss_pts"), r0.terms.at("d1.loss_pts"));
}

TEST(LossCommand, FinetuningEpochRunsItsForecastStepsAndInstalledCountsPickTheStamps) {
  SW_REQUIRE_CLI();
  const auto& f = fixture();
  const int64_t F = f.cfg.model.num_future_frames(), N = f.cfg.model.total_queries();
  auto b = make_batch(f.cfg, torch::zeros({F, 2}));
  // M that puts the *last* num_query queries at stamp 0 and the others at stamps 1..F in reverse blocks
  std::vector<int64_t> want(static_cast<size_t>(N));
  {
    int64_t q = N;
    std::vector<int64_t> caps{f.cfg.model.num_query};
    for (auto k : f.cfg.model.num_fu_query) caps.push_back(k);
    for (size_t s = 0; s < caps.size(); ++s)
      for (int64_t i = 0; i < caps[s]; ++i) want[static_cast<size_t>(--q)] = static_cast<int64_t>(s);
  }
  auto counts = torch::ones({N, F + 1}, torch::kLong);
  for (int64_t q = 0; q < N; ++q) counts[q][want[static_cast<size_t>(q)]] = 100;
  b["tass_counts"] = counts;
  // the second finetuning epoch (1-based: finetune_epoch + 2) runs K = 2 forecast steps
  const int64_t epoch = f.cfg.train.finetune_epoch + 2;
  const auto r = run_loss(save_batch(b, "ft.pt"), epoch);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(r.stamps, want);
  EXPECT_TRUE(r.terms.count("fu1.loss_cls") && r.terms.count("fu2.loss_pts")) << r.output;
  EXPECT_FALSE(r.terms.count("fu3.loss_cls"));
  EXPECT_TRUE(r.terms.count("loss_traj_1s") && r.terms.count("loss_traj_2s")) << r.output;
  // the curriculum's extra planning step (model.extra_plan_step) supervises waypoint K + 1
  EXPECT_EQ(r.terms.count("loss_traj_extra"), f.cfg.model.extra_plan_step ? 1u : 0u) << r.output;
  EXPECT_NE(r.output.find("finetune"), std::string::npos);
}

TEST(LossCommand, ABadBatchFileNamesTheFileAndTheKey) {
  SW_REQUIRE_CLI();
  const auto& f = fixture();
  const int64_t F = f.cfg.model.num_future_frames();
  auto b = make_batch(f.cfg, torch::zeros({F, 2}));
  b.erase("occ");
  const auto missing = save_batch(b, "no_occ.pt");
  auto r = run_loss(missing, 1);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("no_occ.pt"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("'occ'"), std::string::npos) << r.output;
  b = make_batch(f.cfg, torch::zeros({F, 2}));
  b["ego_state"] = torch::zeros({1, 20});
  r = run_loss(save_batch(b, "bad_state.pt"), 1);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("'ego_state' has shape"), std::string::npos) << r.output;
  const std::string junk = f.dir + "/junk.pt";
  std::ofstream(junk) << "not a pickle";
  r = run_loss(junk, 1);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("junk.pt"), std::string::npos) << r.output;
  r = run_loss(missing, 0);  // epochs count from 1
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--epoch must be in [1, "), std::string::npos) << r.output;
}

TEST(LossCommand, ReadsABatchWrittenByPythonTorchSave) {
  SW_REQUIRE_CLI();
  const std::string py = sw::test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no Python with torch";
  const auto& f = fixture();
  const int64_t F = f.cfg.model.num_future_frames();
  const auto ref = run_loss(save_batch(make_batch(f.cfg, torch::zeros({F, 2})), "cpp.pt"), 1);
  ASSERT_EQ(ref.code, 0) << ref.output;
  // Python re-saves the same tensors with torch.save: the same terms
  const std::string out = f.dir + "/py.pt";
  auto r = run(py + " -c \"import torch; d = torch.load('" + f.dir + "/cpp.pt'); torch.save(dict(d), '" + out + "')\"");
  ASSERT_EQ(r.code, 0) << r.output;
  const auto viapy = run_loss(out, 1);
  ASSERT_EQ(viapy.code, 0) << viapy.output;
  EXPECT_EQ(viapy.terms, ref.terms);
}

}  // namespace
