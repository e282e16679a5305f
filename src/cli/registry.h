// Subcommands register themselves here (one file per subcommand, src/cli/cmd_*.cpp), so the program
// only has the commands that exist. A duplicate name is a start-up error.
#pragma once
#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace sw::cli {

struct Command {
  std::string name;
  std::string help;
  /// Adds options to `sub` and returns the action run when the subcommand is chosen (exit code).
  std::function<std::function<int()>(CLI::App& sub)> setup;
};

std::vector<Command>& commands();

struct Register {
  explicit Register(Command c);
};

/// Options shared by commands that read a config: --config FILE and repeated --set key=value.
struct ConfigOptions {
  std::vector<std::string> paths;  ///< merged left to right
  std::vector<std::string> overrides;
  void add_to(CLI::App& app, bool required = true);
};

/// Help text layout for every subcommand: option names without CLI11's internal notation (`--no-x`, not
/// `--no-x{false}`), constraints as a person writes them (`INT in [1, 8]`, `INT >= 0`, `TEXT in {a, b}`) and the
/// default at the end of the description. Set on the top-level app before subcommands are added (they inherit it).
class HelpFormatter : public CLI::Formatter {
 public:
  HelpFormatter();
  std::string make_option_name(const CLI::Option* opt, bool is_positional) const override;
  std::string make_option_opts(const CLI::Option* opt) const override;
  std::string make_option_desc(const CLI::Option* opt) const override;
};

/// Validators for numeric options: the help shows ">= 0" / "> 0" and a rejected value reads "must be >= 0, got -1"
/// (CLI::NonNegativeNumber and CLI::PositiveNumber print their bound, the largest double, in 300 digits).
CLI::Validator at_least(double lo);
CLI::Validator positive();

/// The words of `args` (argv without the program name) that select subcommands, checked against `app`'s tree
/// before CLI11 parses them: an unknown word where a subcommand is expected, or a missing subcommand, gives the
/// message to print (naming the word and the closest subcommand); "" when the words are fine or when CLI11's own
/// message is the right one (unknown options, help requests).
std::string subcommand_error(const CLI::App& app, const std::vector<std::string>& args);

/// Writes a command's text output (JSON, CSV) to `path`; DataError naming the file when it cannot.
void write_text_file(const std::string& path, const std::string& text);

}  // namespace sw::cli
