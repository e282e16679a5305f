// model.backbone.pretrained: ImageNet (or any) ResNet weights for the image backbone at the start of a fresh
// training run (a resumed run restores its own weights instead).
#pragma once
#include <string>

#include "models/resnet.h"

namespace sw {

struct PretrainedBackboneReport {
  std::string format;   ///< "checkpoint" (a sparseworld checkpoint) or "state_dict" (a torch.save'd {name: tensor})
  int64_t loaded = 0;   ///< tensors copied into the backbone (parameters + buffers)
  int64_t ignored = 0;  ///< tensors of the file that are not backbone tensors (e.g. fc.*, the decoder of a checkpoint)
};

/// Loads every parameter and buffer of `backbone` from `path`:
///  - a sparseworld checkpoint (from `train` or `import`): the keys model/img_backbone.<name>;
///  - a file of {name: tensor} written by torch.save (as scripts/convert_reference_checkpoint.py writes, or a
///    torchvision ResNet's state_dict()), names with or without an "img_backbone." or "backbone." prefix
///    (torchvision, mmdet and the reference use the same names below the prefix; "fc.*" is ignored).
/// Throws DataError naming the file and the tensors that are missing or have another shape; the backbone is
/// left unchanged then.
PretrainedBackboneReport load_pretrained_backbone(ResNetImpl& backbone, const std::string& path);

}  // namespace sw
