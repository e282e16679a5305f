// `sparseworld <subcommand>`: the only place that catches exceptions. Exit codes (README, "The sparseworld
// program"): 0 success, 1 data or runtime error, 2 usage or configuration error.
#include <algorithm>
#include <iostream>

#include "cli/registry.h"
#include "core/blas.h"
#include "core/cpu_allocator.h"
#include "core/error.h"
#include "core/log.h"
#include "core/threads.h"
#include "core/torch_compat.h"
#include "core/version.h"

int main(int argc, char** argv) {
  sw::install_cpu_caching_allocator();
  sw::configure_intra_op_threads();  // one thread per physical core (core/threads.h)
  CLI::App app{"SparseWorld: 4D occupancy world model (training, evaluation, export)", "sparseworld"};
  app.formatter(std::make_shared<sw::cli::HelpFormatter>());  // inherited by every subcommand added below
  app.require_subcommand(1);
  app.fallthrough();  // program options (--log-level) are accepted after the subcommand too; inherited
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off (before or after the subcommand)")
      ->capture_default_str();
  // built only when asked for: the BLAS lookup (core/blas.h) stays out of every other command's start-up
  app.set_version_flag("--version", std::function<std::string()>([] {
                         return std::string("sparseworld ") + sw::version() + " (LibTorch " +
                                sw::compat::torch_version() + ", CPU BLAS " + sw::blas_info().name + ")";
                       }));

  auto& cmds = sw::cli::commands();
  std::sort(cmds.begin(), cmds.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  std::function<int()> action;
  for (auto& c : cmds) {
    CLI::App* sub = app.add_subcommand(c.name, c.help);
    auto run = c.setup(*sub);
    sub->callback([&action, run] { action = run; });
  }
  if (argc == 1) {  // a bare `sparseworld`: the list of subcommands
    std::cout << app.help();
    return 2;
  }
  // CLI11 reports a mistyped subcommand as "A subcommand is required" or as an unexpected argument; name the word
  // and the closest subcommand instead
  const std::string word_error = sw::cli::subcommand_error(app, std::vector<std::string>(argv + 1, argv + argc));
  if (!word_error.empty()) {
    std::cerr << "sparseworld: error: " << word_error << std::endl;
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  try {
    sw::log::init(log_level, 0);
    sw::log::route_torch_warnings();  // before any LibTorch work of the command
    return action ? action() : 0;
  } catch (const sw::ConfigError& e) {
    std::cerr << "sparseworld: error: " << e.what() << std::endl;
    return 2;
  } catch (const sw::Error& e) {
    std::cerr << "sparseworld: error: " << e.what() << " [" << e.file() << ":" << e.line() << "]" << std::endl;
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "sparseworld: error: " << e.what() << std::endl;
    return 1;
  }
}
