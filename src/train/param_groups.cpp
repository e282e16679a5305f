#include "train/param_groups.h"

#include <map>
#include <numeric>
#include <sstream>
#include <utility>

#include "core/error.h"

namespace sw {

ParamGroups make_param_groups(const torch::nn::Module& module, const std::vector<MultRule>& lr_rules,
                              const std::vector<MultRule>& decay_rules, double lr, double weight_decay) {
  ParamGroups g;
  std::map<std::pair<double, double>, size_t> index;
  std::vector<std::vector<torch::Tensor>> tensors;
  std::vector<bool> lr_used(lr_rules.size(), false), decay_used(decay_rules.size(), false);
  for (const auto& p : module.named_parameters(true)) {
    if (!p.value().requires_grad()) continue;
    const int li = mult_rule_index(p.key(), lr_rules), di = mult_rule_index(p.key(), decay_rules);
    if (li >= 0) lr_used[static_cast<size_t>(li)] = true;
    if (di >= 0) decay_used[static_cast<size_t>(di)] = true;
    const std::pair<double, double> f{li < 0 ? 1.0 : lr_rules[static_cast<size_t>(li)].factor,
                                      di < 0 ? 1.0 : decay_rules[static_cast<size_t>(di)].factor};
    auto it = index.find(f);
    if (it == index.end()) {
      it = index.emplace(f, tensors.size()).first;
      tensors.emplace_back();
      g.lr_mult.push_back(f.first);
      g.decay_mult.push_back(f.second);
      g.num_tensors.push_back(0);
      g.num_elements.push_back(0);
    }
    tensors[it->second].push_back(p.value());
    g.num_tensors[it->second] += 1;
    g.num_elements[it->second] += p.value().numel();
  }
  // a misspelt module name would otherwise do nothing
  const auto check_used = [](const std::vector<MultRule>& rules, const std::vector<bool>& used, const char* key) {
    for (size_t i = 0; i < rules.size(); ++i)
      if (!used[i])
        SW_THROW(ConfigError, "config key '", key, "': '", rules[i].key, "=", rules[i].factor,
                 "' matches no trainable parameter of the model (`sparseworld config params` lists the names, "
                 "e.g. img_backbone, cls_branch)");
  };
  check_used(lr_rules, lr_used, "train.lr_mult");
  check_used(decay_rules, decay_used, "train.decay_mult");
  for (size_t i = 0; i < tensors.size(); ++i) {
    auto opts = std::make_unique<torch::optim::AdamWOptions>(lr * g.lr_mult[i]);
    opts->weight_decay(weight_decay * g.decay_mult[i]);
    g.groups.emplace_back(std::move(tensors[i]), std::move(opts));
  }
  return g;
}

std::string ParamGroups::summary() const {
  std::ostringstream os;
  for (size_t i = 0; i < lr_mult.size(); ++i)
    os << (i ? "; " : "") << "group " << i << ": lr x" << lr_mult[i] << ", decay x" << decay_mult[i] << ", "
       << num_tensors[i] << " tensors, " << num_elements[i] << " values";
  return os.str();
}

void set_group_lrs(torch::optim::Optimizer& opt, const ParamGroups& groups, double lr) {
  auto& pg = opt.param_groups();
  SW_CHECK(pg.size() == groups.lr_mult.size(), "optimiser has ", pg.size(), " parameter groups, the config gives ",
           groups.lr_mult.size());
  for (size_t i = 0; i < pg.size(); ++i)
    static_cast<torch::optim::AdamWOptions&>(pg[i].options()).lr(lr * groups.lr_mult[i]);
}

int64_t ParamGroups::total_tensors() const {
  return std::accumulate(num_tensors.begin(), num_tensors.end(), int64_t{0});
}

int64_t ParamGroups::total_elements() const {
  return std::accumulate(num_elements.begin(), num_elements.end(), int64_t{0});
}

}  // namespace sw
