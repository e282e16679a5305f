// `sparseworld config show|docs`: print the resolved config or the key reference.
#include <iostream>

#include "cli/registry.h"
#include "core/config.h"

namespace {

sw::cli::Register reg{{"config", "Show the resolved configuration or the reference of every key",
                       [](CLI::App& app) -> std::function<int()> {
                         app.require_subcommand(1);
                         auto opts = std::make_shared<sw::cli::ConfigOptions>();
                         auto* show = app.add_subcommand("show", "Print the fully resolved YAML (bases merged, overrides applied)");
                         opts->add_to(*show, false);
                         auto hash = std::make_shared<bool>(false);
                         show->add_flag("--hash", *hash, "print only the config hash");
                         app.add_subcommand("docs", "Print the Markdown reference of every key (docs/config.md)");
                         return [&app, opts, hash, show]() {
                           if (show->parsed()) {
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
