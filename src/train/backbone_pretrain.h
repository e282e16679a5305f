// `sparseworld pretrain-backbone`: the image backbone trained for per-pixel semantic segmentation of camera images,
// the stand-in for the paper's nuImages-pretrained ResNet when no pretrained weights exist (the tiny model of the
// synthetic demo). Labels: the semantic maps `sparseworld synth` writes next to its images
// (semantic/samples/CAM_*/*.npz, member `semantics`, H x W uint8: the Occ3D class 0..16 of the surface a pixel sees,
// 17 = sky). Only the training split's images are used; the held-out split measures the result.
//
// Network: the config's ResNet (model.backbone.depth, BatchNorm in training mode, nothing frozen) + a linear head
// per level (1x1 convolution of C2..C5 to 18 logits, bilinearly upsampled to the C2 grid and summed); per-pixel
// cross-entropy at the C2 grid (stride 4) against the nearest source pixel of each cell centre, mapped back
// through the sample's augmentation (data.augment's resize range, crop and flip, as in training; the photometric
// jitter of data.augment's parameters whatever data.augment.photometric says, unless `photometric` is off: colour
// augmentation is part of pretraining a backbone, and on the synthetic world the backbone pretrained with it gave
// the better world model, also when the world model itself trains without it; docs/training.md);
// cells outside the source image are ignored. Optionally (`depth_weight` > 0) a second head of the same form
// classifies each cell's camera-frame depth into kPretrainDepthBins log-spaced bins (the maps' `depth` member; sky
// ignored), added to the loss with that weight: a backbone whose features say how far the surface is, the
// synthetic world's stand-in for a depth-pretrained backbone (docs/training.md, "A pretrained backbone").
// AdamW (train.weight_decay), linear warm-up then cosine decay.
// The result is a sparseworld checkpoint whose model/img_backbone.* tensors model.backbone.pretrained loads.
#pragma once
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "config/config.h"
#include "data/image.h"

namespace sw {

struct BackbonePretrainOptions {
  std::string out;              ///< checkpoint to write (atomically)
  int64_t steps = 400;          ///< optimiser steps
  int64_t batch = 8;            ///< images per step (drawn uniformly from every training-split camera image)
  double lr = 2e-3;             ///< peak learning rate (AdamW)
  int64_t warmup = 20;          ///< linear warm-up steps from lr / 10
  std::string device = "cpu";   ///< cpu, cuda or auto
  int64_t log_every = 25;       ///< steps between progress lines
  int64_t eval_images = 240;    ///< held-out images scored at the end (test transform); 0 = none
  bool photometric = true;      ///< photometric jitter of the training images (data.augment's parameters)
  double depth_weight = 0;      ///< weight of the per-cell depth-bin cross-entropy; 0 = no depth head
};

/// The depth head's bins: log-spaced over [kPretrainDepthMin, kPretrainDepthMax] metres of camera-frame depth,
/// bin k = floor(K ln(z / min) / ln(max / min)) clamped to [0, K).
constexpr int kPretrainDepthBins = 48;
constexpr double kPretrainDepthMin = 1.0, kPretrainDepthMax = 80.0;
/// The bin of depth z (metres, > 0) and the depth a bin stands for (the geometric centre of its interval).
int depth_bin(double z);
double depth_bin_centre(int bin);

struct BackbonePretrainReport {
  int64_t steps = 0;
  int64_t train_images = 0, val_images = 0;  ///< images available in each split
  double seconds = 0;
  double first_loss = 0, last_loss = 0;      ///< mean cross-entropy of the first / last `log_every` steps
  // held-out images (test transform), pixels of the label grid inside the image:
  double val_pixel_accuracy = 0;             ///< arg-max class == label
  double val_majority_share = 0;             ///< share of the most frequent label (a constant classifier's accuracy)
  double val_miou = 0;                       ///< mean IoU over the classes present in the labels
  std::vector<double> val_class_iou;         ///< 18 entries (0..16, 17 = sky); NaN where a class is absent
  // with the depth head (else NaN): mean depth cross-entropy of the first / last window, and on the held-out cells
  // that see a surface: the share in the right bin and the mean |z_bin_centre - z| / z
  double first_depth_loss = std::nan(""), last_depth_loss = std::nan("");
  double val_depth_bin_accuracy = std::nan(""), val_depth_abs_rel = std::nan("");
  std::string json() const;
};

/// Path of the semantic map of the image at `image_filename` (a sample_data filename) under `dataroot`.
std::string semantic_map_path(const std::string& dataroot, const std::string& image_filename);

/// Reads a semantic map: (H, W) uint8 in [0, 17], and its `depth` member when there is one ((H, W) uint16,
/// camera-frame depth in decimetres, 0 = sky). DataError naming the file when it is missing, has no `semantics`
/// member, is not 2-D uint8, holds a value above 17, or has a `depth` member of another dtype or shape.
struct SemanticMap {
  int height = 0, width = 0;
  std::vector<uint8_t> labels;     ///< row-major
  std::vector<uint16_t> depth_dm;  ///< row-major; empty when the file has no `depth` member
};
SemanticMap read_semantic_map(const std::string& path);

/// The label grid of an image augmented by `aug`: for each cell (i, j) of a grid_h x grid_w grid over the
/// aug.out_h x aug.out_w network input, the label of the source pixel under the cell centre
/// ((j + 0.5) out_w / grid_w, (i + 0.5) out_h / grid_h), mapped back through flip, crop and resize (the resize from
/// the map's own size to (aug.resize_w, aug.resize_h), as the image pipeline resizes whatever the real size), or 255
/// where that point lies outside the resized source (the zero-filled part of the input). Row-major, grid_h * grid_w
/// entries.
std::vector<uint8_t> augmented_label_grid(const SemanticMap& map, const ImageAug& aug, int grid_h, int grid_w);
/// The same grid of the map's depth (decimetres; 0 outside the resized source and where the pixel sees sky).
/// sw::Error when the map has no depth.
std::vector<uint16_t> augmented_depth_grid(const SemanticMap& map, const ImageAug& aug, int grid_h, int grid_w);

/// Trains and writes the backbone (see the file comment). Throws DataError when the training split has no
/// semantic maps (real nuScenes has none: load nuImages/ImageNet weights with model.backbone.pretrained instead).
BackbonePretrainReport pretrain_backbone(const Config& cfg, const BackbonePretrainOptions& opt);

}  // namespace sw
