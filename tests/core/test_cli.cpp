// The `sparseworld` program as a user runs it: subcommand list, help, exit codes of config errors.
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
