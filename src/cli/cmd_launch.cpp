// `sparseworld launch --nproc N -- train ...`: torchrun for one host.
#include <iostream>

#include "cli/registry.h"
#include "train/process_launch.h"

namespace {

struct LaunchArgs {
  int nproc = 1;
  int master_port = 0;
  std::vector<std::string> command;
};

sw::cli::Register register_launch{{"launch", "Start N processes of a subcommand with torchrun's environment (one host)",
                       [](CLI::App& app) -> std::function<int()> {
                         auto a = std::make_shared<LaunchArgs>();
                         app.add_option("--nproc,-n", a->nproc, "processes (one per device)")->required()->check(CLI::Range(1, 1024));
                         app.add_option("--master-port", a->master_port, "rendezvous port (default: a free one)");
                         app.add_option("command", a->command, "subcommand and its arguments, after --")->required();
                         app.positionals_at_end();
                         return [a]() {
                           std::vector<std::string> argv{sw::self_executable()};
                           argv.insert(argv.end(), a->command.begin(), a->command.end());
                           const int port = a->master_port > 0 ? a->master_port : sw::free_tcp_port();
                           return sw::launch_processes(argv, a->nproc, port);
                         };
                       }}};

}  // namespace
