#include "deploy/scene_stream.h"

#include <spdlog/spdlog.h>
#include <torch/cuda.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include "core/error.h"
#include "data/image.h"
#include "io/npz.h"
#include "data/temporal.h"
#include "eval/plan_eval.h"

namespace sw {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

void sync(const torch::Device& d) {
  if (d.is_cuda()) torch::cuda::synchronize();
}

}  // namespace

SceneStreamer::SceneStreamer(SparseWorld& model, const Config& cfg, bool use_cache)
    : model_(model), cfg_(cfg), use_cache_(use_cache), device_(model->parameters().front().device()) {
  tables_ = load_tables(cfg.data);
  TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  // as OccDataset(…, train = false) sets them up
  opts_.temporal = temporal;
  opts_.train = false;
  opts_.load_images = false;
  opts_.load_occ = false;
  opts_.src_h = static_cast<int>(cfg.data.source_size[0]);
  opts_.src_w = static_cast<int>(cfg.data.source_size[1]);
  opts_.in_h = static_cast<int>(cfg.data.input_size[0]);
  opts_.in_w = static_cast<int>(cfg.data.input_size[1]);
  opts_.augment = cfg.data.augment;
  if (cfg.data.ego_state == EgoStateSource::kTable) {
    ego_table_ = std::make_shared<EgoStateTable>(EgoStateTable::load(cfg.data.ego_state_table));
    opts_.ego_state_table = ego_table_.get();
  }
  SW_CHECK(cfg.model.num_views == kNumCameras, "infer: model.num_views is ", cfg.model.num_views, ", the data has ",
           kNumCameras, " cameras");
  model_->eval();
  settings_ = inference_settings(model_, cfg);
}

std::vector<int32_t> SceneStreamer::scene_samples(const std::string& name) const {
  const int32_t s = tables_->find_scene_by_name(name);
  if (s < 0) SW_THROW(DataError, "infer: scene '", name, "' is not in ", tables_->dataroot, "/", tables_->version);
  return tables_->scenes[static_cast<size_t>(s)].samples;
}

torch::Tensor SceneStreamer::load_frame_images(const std::vector<std::string>& paths, size_t first,
                                               const ImageAug& aug) const {
  std::vector<torch::Tensor> imgs;
  for (size_t i = first; i < first + static_cast<size_t>(kNumCameras); ++i)
    imgs.push_back(normalize_image(apply_augmentation(read_jpeg(paths.at(i)), aug)));
  return torch::stack(imgs);
}

StreamSampleResult SceneStreamer::step(int32_t sample) {
  const auto& opts = opts_;
  std::mt19937_64 rng(0);  // unused by the test transform
  const auto t_load = Clock::now();
  LoadedSample s = load_sample(*tables_, sample, opts, rng);
  const TemporalSample ts = build_temporal_sample(*tables_, sample, opts.temporal);
  const auto& history = ts.history_tokens;  // T tokens, t = 0 current
  const int64_t t_frames = cfg_.model.num_frames;
  SW_CHECK(static_cast<int64_t>(history.size()) == t_frames, "infer: ", history.size(), " history frames, model has ",
           t_frames);
  StreamSampleResult r;
  r.token = s.token;
  r.ego2lidar = s.ego2lidar;

  // images of the frames that must go through the backbone (all of them without the cache)
  std::vector<std::pair<std::string, torch::Tensor>> todo;
  for (int64_t t = 0; t < t_frames; ++t) {
    const std::string& tok = history[static_cast<size_t>(t)];
    bool pending = false;
    for (const auto& p : todo) pending = pending || p.first == tok;
    if ((use_cache_ && cache_.contains(tok)) || pending) continue;
    todo.emplace_back(tok, load_frame_images(s.image_paths, static_cast<size_t>(t * kNumCameras), s.aug));
  }
  if (!use_cache_) cache_.retain({});
  r.load_ms = ms_since(t_load);

  torch::NoGradGuard ng;
  sync(device_);
  const auto t0 = Clock::now();
  for (auto& [tok, images] : todo) {
    cache_.put(tok, model_->image_levels(images.to(device_)));
    ++r.frames_computed;
  }
  sync(device_);
  r.backbone_ms = ms_since(t0);
  const auto t1 = Clock::now();
  const auto feats = model_->to_kernel_layout(cache_.assemble(history), 1);
  auto res = run_inference_head(model_, feats, s.ego2img.unsqueeze(0).to(device_), s.ego_state.unsqueeze(0).to(device_),
                                settings_);
  r.result.occupancy = res.occupancy.cpu();  // synchronises
  r.result.trajectory = res.trajectory.cpu();
  r.head_ms = ms_since(t1);
  r.total_ms = ms_since(t0);
  cache_.retain(history);
  return r;
}

torch::Tensor waypoints_lidar_to_ego(const torch::Tensor& waypoints_lidar, const torch::Tensor& ego2lidar) {
  SW_CHECK(waypoints_lidar.dim() == 2 && waypoints_lidar.size(1) == 2 && ego2lidar.sizes() == torch::IntArrayRef({4, 4}),
           "waypoints_lidar_to_ego: expected (F, 2) and (4, 4), got ", waypoints_lidar.sizes(), " and ",
           ego2lidar.sizes());
  // the one LiDAR -> ego conversion of the trajectory files (evaluate_model uses it too), inverted in double
  const auto e = ego2lidar.to(torch::kCPU, torch::kFloat64).contiguous();
  const auto a = e.accessor<double, 2>();
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = a[r][c];
  return plan_lidar_to_ego(waypoints_lidar, m.inverse());
}

void write_sample_outputs(const std::string& out_dir, const StreamSampleResult& r) {
  const auto occ = r.result.occupancy[0].to(torch::kUInt8).contiguous();  // (F+1, X, Y, Z)
  for (int64_t k = 0; k < occ.size(0); ++k) {
    const fs::path dir = fs::path(out_dir) / "predictions" / std::to_string(k);
    fs::create_directories(dir);
    const auto g = occ[k].contiguous();
    SW_CHECK(g.numel() == occ::kGridVoxels, "infer: grid of ", g.sizes(), " is not 200 x 200 x 16");
    std::vector<uint8_t> sem(g.data_ptr<uint8_t>(), g.data_ptr<uint8_t>() + g.numel());
    write_occ3d_labels((dir / (r.token + ".npz")).string(), sem);
  }
}

InferSummary infer_scene(SparseWorld& model, const Config& cfg, const InferOptions& o) {
  SW_CHECK(!o.out_dir.empty(), "infer: no output folder");
  SceneStreamer streamer(model, cfg, o.use_cache);
  const auto samples = streamer.scene_samples(o.scene);
  SW_CHECK(!samples.empty(), "infer: scene '", o.scene, "' has no key frames");
  fs::create_directories(o.out_dir);
  std::ofstream lat(fs::path(o.out_dir) / "latency.csv");
  lat << "token,backbone_ms,head_ms,total_ms\n";
  std::map<std::string, torch::Tensor> plans;  // token -> (F, 2) current ego frame (trajectories.json)
  InferSummary sum;
  for (size_t i = 0; i < samples.size(); ++i) {
    auto r = streamer.step(samples[i]);
    if (o.write_predictions) write_sample_outputs(o.out_dir, r);
    plans[r.token] = waypoints_lidar_to_ego(r.result.trajectory[0], r.ego2lidar);
    lat << r.token << "," << r.backbone_ms << "," << r.head_ms << "," << r.total_ms << "\n";
    spdlog::info("infer {}/{} {}: backbone {:.1f} ms ({} new frame{}), head {:.1f} ms, total {:.1f} ms (load {:.1f} ms)",
                 i + 1, samples.size(), r.token, r.backbone_ms, r.frames_computed, r.frames_computed == 1 ? "" : "s",
                 r.head_ms, r.total_ms, r.load_ms);
    sum.samples += 1;
    sum.frames_computed += r.frames_computed;
    sum.mean_backbone_ms += r.backbone_ms;
    sum.mean_head_ms += r.head_ms;
    sum.mean_total_ms += r.total_ms;
  }
  // the header says the frame, so eval-plan scores the file without --frame (docs/evaluation.md)
  write_plan_file((fs::path(o.out_dir) / "trajectories.json").string(), plans, PlanFrame::kEgo);
  const double n = static_cast<double>(sum.samples);
  sum.mean_backbone_ms /= n;
  sum.mean_head_ms /= n;
  sum.mean_total_ms /= n;
  spdlog::info("infer: scene {}: {} samples, {} backbone frames, mean backbone {:.1f} ms, head {:.1f} ms, total {:.1f} ms",
               o.scene, sum.samples, sum.frames_computed, sum.mean_backbone_ms, sum.mean_head_ms, sum.mean_total_ms);
  return sum;
}

}  // namespace sw
