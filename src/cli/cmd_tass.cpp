// `sparseworld tass assign`: the TASS max-proportion assignment (docs/model.md §7.2) of a counts matrix.
// `sparseworld tass show --checkpoint C`: the statistics matrix of a checkpoint and its assignment.
#include <iostream>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "io/checkpoint_file.h"
#include "models/tass.h"

namespace {

sw::cli::Register register_tass{{"tass", "Temporal-Aware Self-Scheduling tools (docs/model.md §7)",
                       [](CLI::App& app) -> std::function<int()> {
                         app.require_subcommand(1);
                         auto* assign = app.add_subcommand(
                             "assign",
                             "Assign query timestamps from a statistics matrix (CSV: one query per line, comma-separated "
                             "non-negative counts); prints one stamp per line, in row order");
                         auto counts = std::make_shared<std::string>();
                         auto caps = std::make_shared<std::string>("720,60,60,60,60,40,40");
                         assign->add_option("--counts", *counts, "counts matrix, CSV")->required();
                         assign->add_option("--capacities", *caps, "bucket sizes per stamp, comma-separated; they must "
                                            "sum to the number of rows")->capture_default_str();
                         auto* show = app.add_subcommand(
                             "show",
                             "Summarise the TASS statistics matrix of a checkpoint (per-stamp totals, per-query argmax "
                             "histogram) and its assignment (stamp counts, first rows)");
                         auto ckpt = std::make_shared<std::string>();
                         auto rows = std::make_shared<int64_t>(10);
                         auto show_caps = std::make_shared<std::string>();
                         show->add_option("--checkpoint", *ckpt, "checkpoint (sparseworld train or import)")->required();
                         show->add_option("--rows", *rows, "first rows of the assignment to print")
                             ->capture_default_str()
                             ->check(sw::cli::at_least(0));
                         show->add_option("--capacities", *show_caps,
                                          "bucket sizes per stamp (default: model.num_query and model.num_fu_query of "
                                          "the checkpoint's config)");
                         auto run_show = [ckpt, rows, show_caps]() {
                           sw::CheckpointReader r(*ckpt);
                           SW_CHECK(r.has("meta/tass_counts") || r.has("model/num_stamps_all"), "'", *ckpt,
                                    "' holds no TASS statistics (meta/tass_counts or model/num_stamps_all)");
                           const torch::Tensor m =
                               r.has("meta/tass_counts") ? r.tensor("meta/tass_counts") : r.tensor("model/num_stamps_all");
                           std::vector<int64_t> capacities;
                           sw::SchedulingMode mode = sw::SchedulingMode::kTass;
                           if (r.has("meta/config_yaml")) {
                             const sw::Config c = sw::config_from_yaml_text(r.text("meta/config_yaml"), *ckpt + ":meta/config_yaml");
                             capacities = c.model.stamp_capacities();
                             mode = c.train.scheduling;
                           }
                           if (!show_caps->empty()) capacities = sw::parse_capacities(*show_caps);
                           SW_CHECK(!capacities.empty(), "'", *ckpt, "' has no config (meta/config_yaml): pass --capacities");
                           std::vector<int64_t> in_use;
                           if (r.has("meta/stamps")) {
                             auto st = r.tensor("meta/stamps").to(torch::kLong).contiguous();
                             if (st.numel() == m.size(0)) in_use.assign(st.data_ptr<int64_t>(), st.data_ptr<int64_t>() + st.numel());
                           }
                           std::cout << "checkpoint " << *ckpt << "\n" << sw::tass_summary(m, capacities, mode, *rows, in_use);
                           return 0;
                         };
                         return [counts, caps, show, run_show]() {
                           if (show->parsed()) return run_show();
                           const std::vector<int64_t> capacities = sw::parse_capacities(*caps);
                           const auto rows = sw::read_counts_csv(*counts);
                           if (rows.front().size() != capacities.size())
                             SW_THROW(sw::ConfigError, "--capacities has ", capacities.size(), " values but '", *counts,
                                      "' has ", rows.front().size(), " columns");
                           int64_t sum = 0;
                           for (int64_t c : capacities) sum += c;
                           if (sum != static_cast<int64_t>(rows.size()))
                             SW_THROW(sw::ConfigError, "--capacities sum to ", sum, " but '", *counts, "' has ",
                                      rows.size(), " rows (one per query)");
                           std::string out;
                           for (int64_t s : sw::assign_max_proportion(rows, capacities)) out += std::to_string(s) + "\n";
                           std::cout << out;
                           return 0;
                         };
                       }}};

}  // namespace
