// model.backbone.pretrained: the image backbone's weights from a sparseworld checkpoint or a torch.save'd state
// dict (torchvision / mmdet names), all-or-nothing, errors naming the file and the tensors.
#include <torch/torch.h>

#include <fstream>

#include "core/error.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train/pretrained_backbone.h"

namespace sw {
namespace {

ResNet make_resnet(int64_t depth, uint64_t seed) {
  torch::manual_seed(seed);
  return ResNet(ResNetOptions().depth(depth).frozen_stages(-1).norm_eval(false));
}

std::map<std::string, torch::Tensor> state_of(ResNetImpl& m) {
  std::map<std::string, torch::Tensor> s;
  for (auto& p : m.named_parameters(true)) s[p.key()] = p.value().detach().clone();
  for (auto& b : m.named_buffers(true)) s[b.key()] = b.value().detach().clone();
  return s;
}

void expect_state_equal(ResNetImpl& m, const std::map<std::string, torch::Tensor>& want) {
  const auto got = state_of(m);
  ASSERT_EQ(got.size(), want.size());
  for (const auto& [name, t] : want) EXPECT_TRUE(torch::equal(got.at(name), t)) << name;
}

/// A {name: tensor} file in torch.save's zip format (what Python's torch.save and torch::pickle_save write).
void write_state_dict(const std::string& path, const std::map<std::string, torch::Tensor>& s) {
  c10::Dict<std::string, torch::Tensor> d;
  for (const auto& [k, v] : s) d.insert(k, v);
  const auto bytes = torch::pickle_save(c10::IValue(d));
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string error_of(const std::function<void()>& f) { return test::error_of<DataError>(f); }

TEST(PretrainedBackbone, LoadsTheBackboneOfASparseWorldCheckpoint) {
  test::TempDir d;
  ResNet src = make_resnet(18, 1);
  {
    torch::NoGradGuard ng;
    src->named_buffers()["bn1.running_mean"].fill_(0.5);  // statistics are loaded too, not only parameters
  }
  const auto want = state_of(*src);
  CheckpointWriter w;
  w.put_module("model/img_backbone.", *src);
  w.put("model/pts_bbox_head.something", torch::ones({3}));  // the rest of a model: not the backbone's business
  w.commit(d / "ckpt.pt");
  ResNet dst = make_resnet(18, 2);
  ASSERT_FALSE(torch::equal(dst->named_parameters()["conv1.weight"], want.at("conv1.weight")));
  const auto rep = load_pretrained_backbone(*dst, d / "ckpt.pt");
  EXPECT_EQ(rep.format, "checkpoint");
  EXPECT_EQ(rep.loaded, static_cast<int64_t>(want.size()));
  expect_state_equal(*dst, want);  // parameters and BatchNorm statistics
}

TEST(PretrainedBackbone, LoadsATorchvisionStyleStateDictWithOrWithoutPrefix) {
  test::TempDir d;
  ResNet src = make_resnet(18, 3);
  const auto want = state_of(*src);
  for (const std::string prefix : {"", "backbone.", "img_backbone."}) {
    std::map<std::string, torch::Tensor> file;
    for (const auto& [k, v] : want) file[prefix + k] = v;
    file["fc.weight"] = torch::zeros({1000, 512});  // torchvision's classifier: ignored
    file["fc.bias"] = torch::zeros({1000});
    write_state_dict(d / "sd.pt", file);
    ResNet dst = make_resnet(18, 4);
    const auto rep = load_pretrained_backbone(*dst, d / "sd.pt");
    EXPECT_EQ(rep.format, "state_dict") << prefix;
    EXPECT_EQ(rep.ignored, 2) << prefix;
    expect_state_equal(*dst, want);
  }
}

TEST(PretrainedBackbone, AMismatchNamesFileAndTensorsAndChangesNothing) {
  test::TempDir d;
  ResNet r18 = make_resnet(18, 5);
  write_state_dict(d / "r18.pt", state_of(*r18));
  ResNet r50 = make_resnet(50, 6);
  const auto before = state_of(*r50);
  const std::string e = error_of([&] { load_pretrained_backbone(*r50, d / "r18.pt"); });
  EXPECT_NE(e.find(d / "r18.pt"), std::string::npos) << e;
  EXPECT_NE(e.find("model.backbone.depth"), std::string::npos) << e;
  EXPECT_NE(e.find("layer1.0.conv3.weight"), std::string::npos) << e;  // a bottleneck tensor the file lacks
  expect_state_equal(*r50, before);                                      // all or nothing

  EXPECT_NE(error_of([&] { load_pretrained_backbone(*r50, d / "absent.pt"); }).find("does not exist"), std::string::npos);
  std::ofstream(d / "junk.pt") << "not a weights file";
  EXPECT_NE(error_of([&] { load_pretrained_backbone(*r50, d / "junk.pt"); }).find(d / "junk.pt"), std::string::npos);
  CheckpointWriter w;
  w.put("meta/epoch", int64_t{3});
  w.commit(d / "nobackbone.pt");
  EXPECT_NE(error_of([&] { load_pretrained_backbone(*r50, d / "nobackbone.pt"); }).find("model/img_backbone"),
            std::string::npos);
}

}  // namespace
}  // namespace sw
