#include "train/backbone_pretrain.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <limits>
#include <random>
#include <sstream>

#include "io/json_writer.h"
#include "core/error.h"
#include "data/dataset.h"
#include "data/image.h"
#include "io/npz.h"
#include "data/photometric.h"
#include "data/temporal.h"
#include "eval/occ_metrics.h"
#include "models/resnet.h"
#include "synth/synth_generator.h"
#include "core/device.h"
#include "io/checkpoint_file.h"
#include "train/multi_tensor_adamw.h"

namespace fs = std::filesystem;

namespace sw {

namespace {

constexpr int kSegClasses = 18;  // Occ3D 0..16 + sky
constexpr uint8_t kIgnore = 255;

struct SegImage {
  std::string image, labels;
};

// The camera images of a split's key frames, with their semantic maps.
std::vector<SegImage> split_images(const NuScenesTables& t, const std::string& split) {
  std::vector<SegImage> out;
  for (int32_t scene : resolve_split(t, split))
    for (int32_t s : t.scenes[size_t(scene)].samples)
      for (const char* ch : kCameraOrder) {
        const NuSampleData& sd = t.key_frame(s, ch);
        out.push_back({(fs::path(t.dataroot) / sd.filename).string(), semantic_map_path(t.dataroot, sd.filename)});
      }
  return out;
}

// Per-level 1x1 classifiers of C2..C5 into `outputs` logits, upsampled to the C2 grid and summed.
struct SegHeadImpl : torch::nn::Module {
  SegHeadImpl(const std::vector<int64_t>& channels, int64_t outputs) {
    for (size_t i = 0; i < channels.size(); ++i)
      heads.push_back(register_module("level" + std::to_string(i),
                                      torch::nn::Conv2d(torch::nn::Conv2dOptions(channels[i], outputs, 1))));
  }
  /// levels (N, c_i, h_i, w_i) -> logits (N, outputs, h_0, w_0)
  torch::Tensor forward(const std::vector<torch::Tensor>& levels) {
    const auto size = std::vector<int64_t>{levels[0].size(2), levels[0].size(3)};
    torch::Tensor sum = heads[0]->forward(levels[0]);
    for (size_t i = 1; i < levels.size(); ++i)
      sum = sum + torch::nn::functional::interpolate(
                      heads[i]->forward(levels[i]),
                      torch::nn::functional::InterpolateFuncOptions().size(size).mode(torch::kBilinear).align_corners(false));
    return sum;
  }
  std::vector<torch::nn::Conv2d> heads;
};
TORCH_MODULE(SegHead);

struct Batch {
  torch::Tensor images;  // (B, 3, H, W) float
  torch::Tensor labels;  // (B, gh, gw) long, 255 = ignore
  torch::Tensor depth;   // (B, gh, gw) float metres, 0 = none (sky, outside the source); with_depth only
  torch::Tensor depth_bins;  // (B, gh, gw) long, depth_bin of depth, 255 = none; with_depth only
};

// Loads `idx` with a training draw (train) or the test transform.
Batch load_batch(const std::vector<SegImage>& imgs, const std::vector<size_t>& idx, const Config& cfg, int gh, int gw,
                 bool train, bool photometric, bool with_depth, uint64_t seed) {
  const int in_h = int(cfg.data.input_size[0]), in_w = int(cfg.data.input_size[1]);
  const int src_h = int(cfg.data.source_size[0]), src_w = int(cfg.data.source_size[1]);
  const auto& a = cfg.data.augment;
  Batch b;
  const int64_t B = int64_t(idx.size());
  b.images = torch::empty({B, 3, in_h, in_w}, torch::kFloat);
  b.labels = torch::empty({B, gh, gw}, torch::kLong);
  if (with_depth) {
    b.depth = torch::empty({B, gh, gw}, torch::kFloat);
    b.depth_bins = torch::empty({B, gh, gw}, torch::kLong);
  }
  const size_t plane = size_t(in_h) * size_t(in_w);
  for (int64_t i = 0; i < B; ++i) {
    const SegImage& im = imgs[idx[size_t(i)]];
    std::mt19937_64 rng(seed * 1000003ULL + idx[size_t(i)]);
    const ImageAug aug = train ? train_augmentation(src_h, src_w, in_h, in_w, a.resize_lim[0], a.resize_lim[1],
                                                    a.rand_flip, rng)
                               : test_augmentation(src_h, src_w, in_h, in_w);
    const ImageU8 img = load_augmented_image(im.image, aug);
    float* dst = b.images.data_ptr<float>() + size_t(i) * 3 * plane;
    if (train && photometric)
      photometric_normalize_bgr(img.data.data(), plane, draw_photometric(a, rng), kImageMeanRGB, kImageStdRGB, dst);
    else
      normalize_image_into(img, dst);
    const SemanticMap map = read_semantic_map(im.labels);
    const auto grid = augmented_label_grid(map, aug, gh, gw);
    int64_t* l = b.labels.data_ptr<int64_t>() + size_t(i) * grid.size();
    for (size_t k = 0; k < grid.size(); ++k) l[k] = grid[k];
    if (with_depth) {
      SW_CHECK_DATA(!map.depth_dm.empty(), "semantic map '", im.labels,
                    "' has no 'depth' member, which --depth-weight needs (worlds written by sparseworld synth before "
                    "the depth maps: generate the world again)");
      const auto dgrid = augmented_depth_grid(map, aug, gh, gw);
      float* d = b.depth.data_ptr<float>() + size_t(i) * dgrid.size();
      int64_t* bin = b.depth_bins.data_ptr<int64_t>() + size_t(i) * dgrid.size();
      for (size_t k = 0; k < dgrid.size(); ++k) {
        d[k] = 0.1f * float(dgrid[k]);
        bin[k] = dgrid[k] > 0 ? depth_bin(d[k]) : kIgnore;
      }
    }
  }
  return b;
}

double lr_at(const BackbonePretrainOptions& o, int64_t step) {
  if (step < o.warmup) return o.lr * (0.1 + 0.9 * double(step) / double(std::max<int64_t>(1, o.warmup)));
  const double p = double(step - o.warmup) / double(std::max<int64_t>(1, o.steps - o.warmup));
  return o.lr * (0.01 + 0.99 * 0.5 * (1 + std::cos(M_PI * std::min(1.0, p))));
}

}  // namespace

int depth_bin(double z) {
  const double k =
      kPretrainDepthBins * std::log(z / kPretrainDepthMin) / std::log(kPretrainDepthMax / kPretrainDepthMin);
  return std::clamp(int(std::floor(k)), 0, kPretrainDepthBins - 1);
}

double depth_bin_centre(int bin) {
  const double step = std::log(kPretrainDepthMax / kPretrainDepthMin) / kPretrainDepthBins;
  return kPretrainDepthMin * std::exp((bin + 0.5) * step);
}

std::string semantic_map_path(const std::string& dataroot, const std::string& image_filename) {
  return (fs::path(dataroot) / synth::semantic_map_filename(image_filename)).string();
}

SemanticMap read_semantic_map(const std::string& path) {
  SW_CHECK_DATA(fs::exists(path), "semantic map '", path,
                "' does not exist (sparseworld synth writes one per camera image; --no-semantic-maps skips them)");
  const NpyArray a = read_npy_member(path, "semantics");
  SW_CHECK_DATA(a.descr == "|u1" && a.shape.size() == 2 && !a.fortran_order, "semantic map '", path,
                "' member 'semantics': expected a 2-D C-order uint8 array (H, W), got dtype ", a.descr, " shape ",
                a.shape_str(), a.fortran_order ? " (Fortran order)" : "");
  SemanticMap m;
  m.height = int(a.shape[0]);
  m.width = int(a.shape[1]);
  m.labels = a.data;
  for (uint8_t v : m.labels)
    SW_CHECK_DATA(v < kSegClasses, "semantic map '", path, "': label ", int(v), " is not a class 0..17");
  const std::vector<std::string> members = list_zip_members(path);
  if (std::find(members.begin(), members.end(), "depth.npy") != members.end()) {
    const NpyArray d = read_npy_member(path, "depth");
    SW_CHECK_DATA(d.descr == "<u2" && d.shape == a.shape && !d.fortran_order, "semantic map '", path,
                  "' member 'depth': expected a C-order uint16 array of the semantics' shape ", a.shape_str(),
                  ", got dtype ", d.descr, " shape ", d.shape_str(), d.fortran_order ? " (Fortran order)" : "");
    m.depth_dm.resize(size_t(d.numel()));
    for (size_t i = 0; i < m.depth_dm.size(); ++i)
      m.depth_dm[i] = uint16_t(d.data[2 * i] | (uint16_t(d.data[2 * i + 1]) << 8));
  }
  return m;
}

namespace {

/// For each cell of the grid: the row-major index of the map pixel under its centre, or -1 outside the resized
/// source (augmented_label_grid's mapping).
std::vector<int64_t> augmented_source_pixels(const SemanticMap& map, const ImageAug& aug, int grid_h, int grid_w) {
  std::vector<int64_t> out(size_t(grid_h) * size_t(grid_w), -1);
  const double sx = double(map.width) / aug.resize_w, sy = double(map.height) / aug.resize_h;
  for (int i = 0; i < grid_h; ++i) {
    const double v = (i + 0.5) * aug.out_h / grid_h + aug.crop_y;  // row in the resized image
    if (v < 0 || v >= aug.resize_h) continue;
    const int y = std::min(map.height - 1, int(v * sy));
    for (int j = 0; j < grid_w; ++j) {
      double u = (j + 0.5) * aug.out_w / grid_w;
      if (aug.flip) u = aug.out_w - u;
      u += aug.crop_x;
      if (u < 0 || u >= aug.resize_w) continue;
      const int x = std::min(map.width - 1, int(u * sx));
      out[size_t(i) * grid_w + j] = int64_t(y) * map.width + x;
    }
  }
  return out;
}

}  // namespace

std::vector<uint8_t> augmented_label_grid(const SemanticMap& map, const ImageAug& aug, int grid_h, int grid_w) {
  const std::vector<int64_t> src = augmented_source_pixels(map, aug, grid_h, grid_w);
  std::vector<uint8_t> out(src.size(), kIgnore);
  for (size_t k = 0; k < src.size(); ++k)
    if (src[k] >= 0) out[k] = map.labels[size_t(src[k])];
  return out;
}

std::vector<uint16_t> augmented_depth_grid(const SemanticMap& map, const ImageAug& aug, int grid_h, int grid_w) {
  SW_CHECK(map.depth_dm.size() == map.labels.size(), "augmented_depth_grid: the semantic map has no depth");
  const std::vector<int64_t> src = augmented_source_pixels(map, aug, grid_h, grid_w);
  std::vector<uint16_t> out(src.size(), 0);
  for (size_t k = 0; k < src.size(); ++k)
    if (src[k] >= 0) out[k] = map.depth_dm[size_t(src[k])];
  return out;
}

std::string BackbonePretrainReport::json() const {
  json::Writer w;
  w.begin_object(json::Writer::Layout::kInline).member("steps", steps).member("train_images", train_images);
  w.member("val_images", val_images).key("seconds").number(seconds, 6).key("first_loss").number(first_loss, 6);
  w.key("last_loss").number(last_loss, 6).key("val_pixel_accuracy").number(val_pixel_accuracy, 6);
  w.key("val_majority_share").number(val_majority_share, 6).key("val_miou").number(val_miou, 6);
  w.key("val_class_iou").begin_array();
  for (const double iou : val_class_iou) w.number(iou, 6);
  w.end_array();
  if (!std::isnan(last_depth_loss)) {
    w.key("first_depth_loss").number(first_depth_loss, 6).key("last_depth_loss").number(last_depth_loss, 6);
    w.key("val_depth_bin_accuracy").number(val_depth_bin_accuracy, 6);
    w.key("val_depth_abs_rel").number(val_depth_abs_rel, 6);
  }
  return w.end_object().str();
}

namespace {

/// The held-out images with the test transform and BatchNorm's running statistics: pixel accuracy, the majority
/// share and the IoU per class present (sky included) into `rep`.
void score_held_out(ResNet& net, SegHead& head, SegHead* depth_head, const std::vector<SegImage>& val_imgs,
                    const Config& cfg, const BackbonePretrainOptions& opt, int gh, int gw, const torch::Device& dev,
                    BackbonePretrainReport& rep) {
  torch::NoGradGuard ng;
  net->eval();
  head->eval();
  if (depth_head) (*depth_head)->eval();
  const size_t n = std::min(val_imgs.size(), size_t(opt.eval_images));
  OccConfusion conf(kSegClasses);  // hist[label, prediction]; sky (17) takes the place of free
  double depth_cells = 0, depth_right = 0, abs_rel = 0;
  for (size_t first = 0; first < n; first += size_t(opt.batch)) {
    std::vector<size_t> idx;
    for (size_t k = first; k < std::min(n, first + size_t(opt.batch)); ++k)
      idx.push_back(k * val_imgs.size() / n);  // spread over the held-out scenes
    Batch b = load_batch(val_imgs, idx, cfg, gh, gw, false, false, depth_head != nullptr, 0);
    const std::vector<torch::Tensor> levels = net->forward(b.images.to(dev));
    const torch::Tensor pred = head->forward(levels).argmax(1).cpu();
    conf.add(b.labels.clamp_max(kSegClasses - 1), pred, b.labels.ne(kIgnore), "pretrain-backbone held-out batch");
    if (depth_head) {
      const torch::Tensor bins = (*depth_head)->forward(levels).argmax(1).cpu().contiguous();
      const torch::Tensor& target = b.depth_bins;
      const int64_t* pb = bins.data_ptr<int64_t>();
      const int64_t* tb = target.data_ptr<int64_t>();
      const float* z = b.depth.data_ptr<float>();
      for (int64_t i = 0; i < target.numel(); ++i) {
        if (tb[i] == kIgnore) continue;
        depth_cells += 1;
        depth_right += pb[i] == tb[i];
        abs_rel += std::abs(depth_bin_centre(int(pb[i])) - z[i]) / z[i];
      }
    }
  }
  if (depth_head) {
    rep.val_depth_bin_accuracy = depth_right / std::max(1.0, depth_cells);
    rep.val_depth_abs_rel = abs_rel / std::max(1.0, depth_cells);
    spdlog::info("pretrain-backbone: held-out depth: {:.3f} of the cells in the right bin, mean abs. rel. error {:.3f}",
                 rep.val_depth_bin_accuracy, rep.val_depth_abs_rel);
  }
  // IoU over the classes present in the labels (a class only predicted is not scored), sky included
  rep.val_class_iou = conf.per_class_iou();
  double total = 0, diag = 0, majority = 0, iou_sum = 0;
  int present = 0;
  for (int k = 0; k < kSegClasses; ++k) {
    double row = 0;
    for (int j = 0; j < kSegClasses; ++j) row += double(conf.at(k, j));
    total += row;
    diag += double(conf.at(k, k));
    majority = std::max(majority, row);
    if (row > 0) {
      iou_sum += rep.val_class_iou[size_t(k)];
      ++present;
    } else {
      rep.val_class_iou[size_t(k)] = std::numeric_limits<double>::quiet_NaN();
    }
  }
  rep.val_pixel_accuracy = diag / std::max(1.0, total);
  rep.val_majority_share = majority / std::max(1.0, total);
  rep.val_miou = present ? iou_sum / present : 0;
  spdlog::info("pretrain-backbone: held-out {} images: pixel accuracy {:.3f} (majority class {:.3f}), mIoU {:.3f} "
               "over {} classes",
               n, rep.val_pixel_accuracy, rep.val_majority_share, rep.val_miou, present);
}

/// The depth head's cross-entropy on the cells that see a surface (a batch of nothing but sky gives 0, not the
/// NaN of a mean over nothing).
torch::Tensor depth_loss_of(SegHead& depth_head, const std::vector<torch::Tensor>& levels,
                            const torch::Tensor& depth_bins) {
  const torch::Tensor t = depth_bins.to(levels[0].device());
  if (!t.ne(kIgnore).any().item<bool>()) return torch::zeros({}, levels[0].options());
  return torch::nn::functional::cross_entropy(depth_head->forward(levels), t,
                                              torch::nn::functional::CrossEntropyFuncOptions().ignore_index(kIgnore));
}

/// The sparseworld checkpoint of the backbone (model/img_backbone.*, the report, the config), written atomically.
void write_backbone_checkpoint(ResNet& net, const BackbonePretrainReport& rep, const Config& cfg,
                               const std::string& out) {
  net->to(torch::kCPU);
  CheckpointWriter w;
  w.put_module("model/img_backbone.", *net);
  w.put("meta/kind", std::string("backbone_pretrain"));
  w.put("meta/pretrain_report", rep.json());
  w.put("meta/config_yaml", to_yaml(cfg));
  w.commit(out);
}

}  // namespace

BackbonePretrainReport pretrain_backbone(const Config& cfg, const BackbonePretrainOptions& opt) {
  SW_CHECK(!opt.out.empty(), "pretrain-backbone: --out is required");
  SW_CHECK(opt.steps > 0 && opt.batch > 0, "pretrain-backbone: --steps and --batch must be positive");
  const torch::Device dev = parse_device(opt.device);
  const auto tables = load_tables(cfg.data);
  const std::vector<SegImage> train_imgs = split_images(*tables, cfg.data.train_split);
  std::vector<SegImage> val_imgs;
  if (opt.eval_images > 0 && !cfg.data.val_split.empty()) val_imgs = split_images(*tables, cfg.data.val_split);
  SW_CHECK_DATA(!train_imgs.empty(), "pretrain-backbone: split '", cfg.data.train_split, "' of ", cfg.data.dataroot,
                " has no camera images");
  SW_CHECK_DATA(fs::exists(train_imgs.front().labels), "pretrain-backbone: no semantic map for '",
                train_imgs.front().image, "' (expected ", train_imgs.front().labels,
                "). Semantic maps come with `sparseworld synth`; real nuScenes has none: load ImageNet/nuImages "
                "weights with model.backbone.pretrained instead");

  torch::manual_seed(uint64_t(cfg.seed));
  ResNet net(ResNetOptions().depth(cfg.model.backbone.depth).frozen_stages(-1).norm_eval(false).with_cp(false));
  SW_CHECK(opt.depth_weight >= 0 && std::isfinite(opt.depth_weight),
           "pretrain-backbone: --depth-weight must be >= 0, got ", opt.depth_weight);
  const bool with_depth = opt.depth_weight > 0;  // maps without depth: a DataError from the first batch (load_batch)
  SegHead head(net->out_channels(), kSegClasses);
  // made only when used: without it the random draws, and so the weights, are those of a segmentation-only run
  SegHead depth_head{nullptr};
  if (with_depth) depth_head = SegHead(net->out_channels(), kPretrainDepthBins);
  net->to(dev);
  head->to(dev);
  std::vector<torch::Tensor> params = net->parameters();
  for (auto& p : head->parameters()) params.push_back(p);
  if (with_depth) {
    depth_head->to(dev);
    for (auto& p : depth_head->parameters()) params.push_back(p);
  }
  MultiTensorAdamW optim(params, torch::optim::AdamWOptions(opt.lr).weight_decay(cfg.train.weight_decay),
                         cfg.train.optimizer_impl);

  const int in_h = int(cfg.data.input_size[0]), in_w = int(cfg.data.input_size[1]);
  const int gh = (in_h + 3) / 4, gw = (in_w + 3) / 4;  // the C2 grid (stride 4, rounded up as the convolutions)
  std::mt19937_64 pick(uint64_t(cfg.seed) ^ 0x5e9b1ab5ULL);
  std::uniform_int_distribution<size_t> uni(0, train_imgs.size() - 1);
  auto draw = [&](int64_t step) {
    std::vector<size_t> idx(size_t(opt.batch));
    for (auto& i : idx) i = uni(pick);
    return std::async(std::launch::async, load_batch, std::cref(train_imgs), idx, std::cref(cfg), gh, gw, true,
                      opt.photometric, with_depth, uint64_t(cfg.seed) * 7919ULL + uint64_t(step));
  };
  spdlog::info("pretrain-backbone: ResNet-{} on {} training images ({} held out), {} steps x {} images at {}x{}, "
               "labels on a {}x{} grid, photometric jitter {}, depth head {}, device {}",
               cfg.model.backbone.depth, train_imgs.size(), val_imgs.size(), opt.steps, opt.batch, in_w, in_h, gw, gh,
               opt.photometric ? "on" : "off",
               with_depth ? fmt::format("at weight {} ({} bins)", opt.depth_weight, kPretrainDepthBins) : "off",
               dev.str());

  BackbonePretrainReport rep;
  rep.train_images = int64_t(train_imgs.size());
  rep.val_images = int64_t(val_imgs.size());
  const auto t0 = std::chrono::steady_clock::now();
  net->train();
  head->train();
  if (with_depth) depth_head->train();
  auto next = draw(0);
  double window_loss = 0, window_depth_loss = 0, window_correct = 0, window_pixels = 0;
  int64_t window_steps = 0;
  for (int64_t step = 0; step < opt.steps; ++step) {
    Batch b = next.get();
    if (step + 1 < opt.steps) next = draw(step + 1);
    const double lr = lr_at(opt, step);
    for (auto& g : optim.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
    const torch::Tensor x = b.images.to(dev), y = b.labels.to(dev);
    const std::vector<torch::Tensor> levels = net->forward(x);
    const torch::Tensor logits = head->forward(levels);
    const torch::Tensor loss = torch::nn::functional::cross_entropy(
        logits, y, torch::nn::functional::CrossEntropyFuncOptions().ignore_index(kIgnore));
    const torch::Tensor depth_loss = with_depth ? depth_loss_of(depth_head, levels, b.depth_bins) : torch::Tensor();
    optim.zero_grads();
    (with_depth ? loss + opt.depth_weight * depth_loss : loss).backward();
    optim.step();
    const double l = loss.item<double>();
    if (with_depth) window_depth_loss += depth_loss.item<double>();
    SW_CHECK(std::isfinite(l), "pretrain-backbone: non-finite loss at step ", step, " (lower --lr)");
    {
      torch::NoGradGuard ng;
      const torch::Tensor valid = y.ne(kIgnore);
      window_correct += (logits.argmax(1).eq(y) & valid).sum().item<double>();
      window_pixels += valid.sum().item<double>();
    }
    window_loss += l;
    ++window_steps;
    if ((step + 1) % opt.log_every == 0 || step + 1 == opt.steps) {
      const double mean = window_loss / double(window_steps);
      if (rep.first_loss == 0) rep.first_loss = mean;
      rep.last_loss = mean;
      if (with_depth) {
        rep.last_depth_loss = window_depth_loss / double(window_steps);
        if (std::isnan(rep.first_depth_loss)) rep.first_depth_loss = rep.last_depth_loss;
      }
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      spdlog::info("pretrain-backbone: step {}/{} loss {:.4f}{} pixel accuracy {:.3f} lr {:.2e} ({:.1f} images/s)",
                   step + 1, opt.steps, mean,
                   with_depth ? fmt::format(" depth loss {:.4f}", rep.last_depth_loss) : std::string(),
                   window_correct / std::max(1.0, window_pixels), lr, double((step + 1) * opt.batch) / s);
      window_loss = window_depth_loss = window_correct = window_pixels = 0;
      window_steps = 0;
    }
  }
  rep.steps = opt.steps;

  if (!val_imgs.empty())
    score_held_out(net, head, with_depth ? &depth_head : nullptr, val_imgs, cfg, opt, gh, gw, dev, rep);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  write_backbone_checkpoint(net, rep, cfg, opt.out);
  spdlog::info("pretrain-backbone: wrote {} ({:.0f} s); train with --set model.backbone.pretrained={}", opt.out,
               rep.seconds, opt.out);
  return rep;
}

}  // namespace sw
