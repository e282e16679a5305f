// The `sparseworld` program as a user runs it: subcommand list, help, mistyped subcommands, exit codes, LibTorch's
// warnings.
#include <spdlog/sinks/ostream_sink.h>
#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <map>
#include <regex>
#include <sstream>

#include "core/log.h"
#include "test_util.h"

namespace sw {
namespace {

TEST(Cli, HelpListsOnlyBuiltSubcommands) {
  SW_REQUIRE_CLI();
  auto r = test::run(test::sw_bin() + " --help");
  EXPECT_EQ(r.code, 0) << r.output;
  for (const char* cmd : {"config", "train", "eval", "synth", "data", "tass", "launch", "eval-occ", "eval-plan", "import"})
    EXPECT_NE(r.output.find(cmd), std::string::npos) << cmd << " missing from:\n" << r.output;
  auto sub = test::run(test::sw_bin() + " train --help");
  EXPECT_EQ(sub.code, 0);
  EXPECT_NE(sub.output.find("--resume"), std::string::npos) << sub.output;
}

TEST(Cli, ConfigErrorsExitWithCode2AndOneLine) {
  SW_REQUIRE_CLI();
  auto r = test::run(test::sw_bin() + " config show --set train.lrr=1");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("did you mean 'train.lr'"), std::string::npos) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  auto missing = test::run(test::sw_bin() + " config show --config /nonexistent.yaml");
  EXPECT_EQ(missing.code, 2) << missing.output;
  auto unknown = test::run(test::sw_bin() + " no-such-command");
  EXPECT_EQ(unknown.code, 2) << unknown.output;
}

TEST(Cli, MistypedSubcommandNamesTheWordAndTheClosestSubcommand) {
  SW_REQUIRE_CLI();
  auto top = test::run(test::sw_bin() + " evall --config x.yaml");
  EXPECT_EQ(top.code, 2) << top.output;
  EXPECT_NE(top.output.find("unknown subcommand 'evall'; did you mean 'eval'?"), std::string::npos) << top.output;
  EXPECT_EQ(top.output.find("A subcommand is required"), std::string::npos) << top.output;
  // after options of the program, and one level down
  auto after_opt = test::run(test::sw_bin() + " --log-level debug evall");
  EXPECT_EQ(after_opt.code, 2) << after_opt.output;
  EXPECT_NE(after_opt.output.find("did you mean 'eval'?"), std::string::npos) << after_opt.output;
  auto nested = test::run(test::sw_bin() + " data chek --dataroot /nonexistent");
  EXPECT_EQ(nested.code, 2) << nested.output;
  EXPECT_NE(nested.output.find("unknown subcommand 'data chek'; did you mean 'data check'?"), std::string::npos)
      << nested.output;
  EXPECT_NE(nested.output.find("check, index, inspect"), std::string::npos) << nested.output;
  EXPECT_EQ(nested.output.find("Usage:"), std::string::npos) << "no help text on an error:\n" << nested.output;
  auto config = test::run(test::sw_bin() + " config shwo");
  EXPECT_EQ(config.code, 2) << config.output;
  EXPECT_NE(config.output.find("did you mean 'config show'?"), std::string::npos) << config.output;
  // a missing subcommand names the ones there are
  auto missing = test::run(test::sw_bin() + " tass");
  EXPECT_EQ(missing.code, 2) << missing.output;
  EXPECT_NE(missing.output.find("'tass' needs a subcommand: assign, show"), std::string::npos) << missing.output;
  auto bare = test::run(test::sw_bin());
  EXPECT_EQ(bare.code, 2) << bare.output;
  EXPECT_NE(bare.output.find("synth"), std::string::npos) << bare.output;
  // the program's options also after the subcommand
  auto level = test::run(test::sw_bin() + " config show --log-level warn --config " + std::string(SW_SOURCE_DIR) +
                         "/configs/tiny.yaml");
  EXPECT_EQ(level.code, 0) << level.output;
  // option values that look like subcommand names are values, not subcommands
  auto value = test::run(test::sw_bin() + " config show --set work_dir=eval --config " + std::string(SW_SOURCE_DIR) +
                         "/configs/tiny.yaml");
  EXPECT_EQ(value.code, 0) << value.output;
}

/// The subcommand paths listed by `<cmd> --help` ("data" -> "data check", ...), recursively.
std::vector<std::string> subcommand_paths(const std::string& prefix) {
  std::vector<std::string> out;
  const auto r = test::run(test::sw_bin() + (prefix.empty() ? "" : " " + prefix) + " --help");
  size_t list = r.output.find("Subcommands:");
  if (list == std::string::npos) list = r.output.find("SUBCOMMANDS:");  // CLI11 >= 2.4
  if (list == std::string::npos) return out;
  std::istringstream lines(r.output.substr(list));
  std::string line;
  std::getline(lines, line);
  while (std::getline(lines, line) && line.rfind("  ", 0) == 0) {
    std::istringstream words(line);
    std::string name;
    words >> name;
    if (name.empty() || name[0] == '-') continue;
    const std::string path = prefix.empty() ? name : prefix + " " + name;
    out.push_back(path);
    for (const auto& sub : subcommand_paths(path)) out.push_back(sub);
  }
  return out;
}

TEST(Cli, HelpTextsShowNoInternalsOrHistory) {
  SW_REQUIRE_CLI();
  const std::vector<std::string> paths = subcommand_paths("");
  for (const char* expected : {"train", "data check", "data inspect", "data index", "tass show", "config show", "bench"})
    EXPECT_NE(std::find(paths.begin(), paths.end(), expected), paths.end()) << expected;
  const std::regex huge_number("[0-9]{10,}"), history("(session|before session|the loader before)",
                                                     std::regex::icase);
  std::map<std::string, std::string> help;
  for (const auto& p : paths) {
    const auto r = test::run(test::sw_bin() + " " + p + " --help");
    EXPECT_EQ(r.code, 0) << p << "\n" << r.output;
    help[p] = r.output;
    EXPECT_EQ(r.output.find("{false}"), std::string::npos) << p << ": CLI11's flag notation\n" << r.output;
    EXPECT_EQ(r.output.find("{true}"), std::string::npos) << p << "\n" << r.output;
    EXPECT_FALSE(std::regex_search(r.output, huge_number)) << p << ": a bound no one types\n" << r.output;
    EXPECT_FALSE(std::regex_search(r.output, history)) << p << ": history instead of behaviour\n" << r.output;
    EXPECT_EQ(r.output.find(":INT"), std::string::npos) << p << ": raw validator text\n" << r.output;
    EXPECT_EQ(r.output.find("NONNEGATIVE"), std::string::npos) << p << "\n" << r.output;
    EXPECT_EQ(r.output.find("POSITIVE"), std::string::npos) << p << "\n" << r.output;
  }
  EXPECT_NE(help["tass show"].find("--rows INT >= 0"), std::string::npos) << help["tass show"];
  EXPECT_NE(help["tass show"].find("(default: 10)"), std::string::npos) << help["tass show"];
  EXPECT_NE(help["train"].find("--no-progress "), std::string::npos) << help["train"];
  EXPECT_NE(help["visualize"].find("--scale INT in [1, 8]"), std::string::npos) << help["visualize"];
  EXPECT_NE(help["bench"].find("--mode TEXT in {infer, loader, train} REQUIRED"), std::string::npos) << help["bench"];
}

TEST(Cli, ExitCodesFollowOneConvention) {
  SW_REQUIRE_CLI();
  test::TempDir d;
  // 2: usage (unknown option, bad option value) and configuration
  EXPECT_EQ(test::run(test::sw_bin() + " config show --no-such-option").code, 2);
  auto rows = test::run(test::sw_bin() + " tass show --checkpoint x --rows -1");
  EXPECT_EQ(rows.code, 2) << rows.output;
  EXPECT_NE(rows.output.find("--rows: must be >= 0, got -1"), std::string::npos) << rows.output;
  EXPECT_FALSE(std::regex_search(rows.output, std::regex("[0-9]{10,}"))) << rows.output;
  EXPECT_EQ(test::run(test::sw_bin() + " export --config x.yaml --checkpoint k --out o --device tpu").code, 2);
  // 1: data (a data root without tables, a missing checkpoint)
  auto no_tables = test::run(test::sw_bin() + " data check --dataroot " + d.path.string());
  EXPECT_EQ(no_tables.code, 1) << no_tables.output;
  EXPECT_EQ(test::run(test::sw_bin() + " tass show --checkpoint " + (d / "absent.pt")).code, 1);
}

TEST(Cli, LibTorchWarningsGoToTheLogNotToStderr) {
  // LibTorch 1.13 prints TORCH_WARN through glog ("WARNING: Logging before InitGoogleLogging() ...") on stderr
  std::ostringstream captured;
  auto logger = std::make_shared<spdlog::logger>("torch_capture", std::make_shared<spdlog::sinks::ostream_sink_mt>(captured));
  logger->set_level(spdlog::level::trace);
  logger->set_pattern("[%l] %v");
  const auto previous = spdlog::default_logger();
  spdlog::set_default_logger(logger);
  log::route_torch_warnings();
  testing::internal::CaptureStderr();
  TORCH_WARN("scatter_reduce() is in beta and the API may change at any time.");
  TORCH_WARN("a warning the user can act on");
  const at::Tensor idx = at::tensor(std::vector<int64_t>{0, 0, 2});
  const at::Tensor out = at::zeros({3}).scatter_reduce(0, idx, at::ones({3}), "amax");  // LibTorch 1.13 warns once
  const std::string err = testing::internal::GetCapturedStderr();
  spdlog::set_default_logger(previous);
  EXPECT_EQ(err, "");
  EXPECT_FLOAT_EQ(out[0].item<float>(), 1.0f);
  EXPECT_NE(captured.str().find("[debug] LibTorch: scatter_reduce() is in beta"), std::string::npos) << captured.str();
  EXPECT_NE(captured.str().find("[warning] LibTorch: a warning the user can act on"), std::string::npos)
      << captured.str();
}

TEST(Cli, ConfigShowPrintsTheResolvedYaml) {
  SW_REQUIRE_CLI();
  auto r = test::run(test::sw_bin() + " config show --config " + std::string(SW_SOURCE_DIR) +
                     "/configs/tiny.yaml --set model.num_layers=2 --set model.num_refines=[1,4]");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("num_layers: 2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("depth: 18"), std::string::npos) << r.output;  // from tiny.yaml
}

}  // namespace
}  // namespace sw
