// `sparseworld config show|docs|params`: print the resolved config, the key reference, or the model's trainable
// parameters with the lr / weight-decay factors the config's parameter groups give them.
#include <cstdio>
#include <iostream>

#include "cli/registry.h"
#include "config/config.h"
#include "models/sparse_world.h"
#include "train/param_groups.h"

namespace {

sw::cli::Register register_config{{"config", "Show the resolved configuration or the reference of every key",
                       [](CLI::App& app) -> std::function<int()> {
                         app.require_subcommand(1);
                         auto opts = std::make_shared<sw::cli::ConfigOptions>();
                         auto* show = app.add_subcommand("show", "Print the fully resolved YAML (bases merged, overrides applied)");
                         opts->add_to(*show, false);
                         auto hash = std::make_shared<bool>(false);
                         show->add_flag("--hash", *hash, "print only the config hash");
                         app.add_subcommand("docs", "Print the Markdown reference of every key (docs/config.md)");
                         auto popts = std::make_shared<sw::cli::ConfigOptions>();
                         auto* params = app.add_subcommand(
                             "params", "List the model's trainable parameters with their lr and weight-decay factors "
                                       "(train.lr_mult / train.decay_mult)");
                         popts->add_to(*params, false);
                         return [&app, opts, popts, hash, show, params]() {
                           if (params->parsed()) {
                             const sw::Config c = sw::load_config(popts->paths, popts->overrides);
                             sw::SparseWorld model(c.model, c.data.input_size[0], c.data.input_size[1]);
                             const auto lr_rules = sw::parse_mult_rules(c.train.lr_mult, "train.lr_mult");
                             const auto wd_rules = sw::parse_mult_rules(c.train.decay_mult, "train.decay_mult");
                             // builds the groups only to apply the same checks as training (unmatched rules)
                             const sw::ParamGroups g =
                                 sw::make_param_groups(*model, lr_rules, wd_rules, c.train.lr, c.train.weight_decay);
                             int64_t total = 0;
                             std::printf("%-72s %12s %8s %8s\n", "parameter", "values", "lr x", "decay x");
                             for (const auto& p : model->named_parameters(true)) {
                               if (!p.value().requires_grad()) continue;
                               total += p.value().numel();
                               std::printf("%-72s %12lld %8g %8g\n", p.key().c_str(),
                                           static_cast<long long>(p.value().numel()), sw::mult_for(p.key(), lr_rules),
                                           sw::mult_for(p.key(), wd_rules));
                             }
                             std::printf("%lld trainable values; %s\n", static_cast<long long>(total),
                                         g.summary().c_str());
                           } else if (show->parsed()) {
                             sw::Config c = sw::load_config(opts->paths, opts->overrides);
                             if (*hash) std::cout << sw::config_hash(c) << "\n";
                             else std::cout << sw::to_yaml(c);
                           } else {
                             std::cout << sw::config_reference_markdown();
                           }
                           return 0;
                         };
                       }}};

}  // namespace
