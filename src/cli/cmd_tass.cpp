// `sparseworld tass assign`: the TASS max-proportion assignment (model-spec 7.2) of a counts matrix.
#include <iostream>

#include "cli/registry.h"
#include "core/error.h"
#include "train/tass.h"

namespace {

sw::cli::Register reg{{"tass", "Temporal-Aware Self-Scheduling tools (model-spec 7)",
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
                         return [counts, caps]() {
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
