#include "config/config.h"

#include <algorithm>
#include <limits>

#include "test_util.h"

namespace sw {
namespace {

using test::TempDir;
using test::write_file;

std::string error_of(const std::function<void()>& f) { return test::error_of<ConfigError>(f, "<no ConfigError thrown>"); }

TEST(Config, DefaultsArePaperMainConfig) {
  Config c = load_config("");
  EXPECT_EQ(c.model.num_query, 720);
  EXPECT_EQ(c.model.total_queries(), 1040);
  EXPECT_EQ(c.model.num_refines, (std::vector<int64_t>{1, 4, 16, 24, 32, 48}));
  EXPECT_EQ(c.model.backbone.depth, 50);
  EXPECT_DOUBLE_EQ(c.train.lr, 2e-4);
  EXPECT_EQ(c.train.epochs, 64);
  EXPECT_EQ(c.seed, 17);
  EXPECT_EQ(c.model.level_weight_pairing, LevelWeightPairing::kReference);
}

TEST(Config, BaseInheritanceDeepMergeLaterWins) {
  TempDir d;
  write_file(d / "a.yaml", "model:\n  num_layers: 3\n  num_refines: [1, 2, 3]\n  embed_dims: 64\ntrain:\n  lr: 0.1\n");
  write_file(d / "b.yaml", "model:\n  embed_dims: 128\n");
  write_file(d / "sub/c.yaml", "_base_: [../a.yaml, ../b.yaml]\ntrain:\n  epochs: 7\n");
  Config c = load_config(d / "sub/c.yaml");
  EXPECT_EQ(c.model.num_layers, 3);      // from a
  EXPECT_EQ(c.model.embed_dims, 128);    // b wins over a
  EXPECT_DOUBLE_EQ(c.train.lr, 0.1);     // deep merge keeps a's train.lr
  EXPECT_EQ(c.train.epochs, 7);          // the file itself
  EXPECT_EQ(c.model.num_query, 720);     // schema default
}

TEST(Config, OverridesAreTypedAndAcceptLists) {
  Config c = load_config("", {"model.num_layers=2", "model.num_refines=[1,4]", "train.lr=1e-3",
                              "model.adaptive_scaling=false", "data.version=v1.0-mini"});
  EXPECT_EQ(c.model.num_layers, 2);
  EXPECT_EQ(c.model.num_refines, (std::vector<int64_t>{1, 4}));
  EXPECT_DOUBLE_EQ(c.train.lr, 1e-3);
  EXPECT_FALSE(c.model.adaptive_scaling);
  EXPECT_EQ(c.data.version, "v1.0-mini");
}

TEST(Config, UnknownKeySuggestsTheNearestNameWithFileAndLine) {
  TempDir d;
  write_file(d / "x.yaml", "model:\n  num_layer: 6\n");
  std::string msg = error_of([&] { load_config(d / "x.yaml"); });
  EXPECT_NE(msg.find("x.yaml:2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("model.num_layer"), std::string::npos) << msg;
  EXPECT_NE(msg.find("did you mean 'model.num_layers'"), std::string::npos) << msg;
}

TEST(Config, UnknownOverrideKeyNamesTheFlag) {
  std::string msg = error_of([] { load_config("", {"train.lrr=1"}); });
  EXPECT_NE(msg.find("--set train.lrr=1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("did you mean 'train.lr'"), std::string::npos) << msg;
}

TEST(Config, WrongTypeNamesKeyAndValue) {
  std::string msg = error_of([] { load_config("", {"model.num_layers=six"}); });
  EXPECT_NE(msg.find("model.num_layers"), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected int, got 'six'"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model.num_layers=1.5"}); });
  EXPECT_NE(msg.find("expected int"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model.num_refines=[1,x]"}); });
  EXPECT_NE(msg.find("element 1"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model.adaptive_scaling=maybe"}); });
  EXPECT_NE(msg.find("expected bool"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model=3"}); });
  EXPECT_NE(msg.find("expected a mapping"), std::string::npos) << msg;
}

TEST(Config, OutOfRangeAndBadChoice) {
  std::string msg = error_of([] { load_config("", {"model.dropout=1.5"}); });
  EXPECT_NE(msg.find("value 1.5 is out of range: must be in [0, 1]"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model.level_weight_pairing=papr"}); });
  EXPECT_NE(msg.find("did you mean 'paper'"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model.backbone.depth=42"}); });
  EXPECT_NE(msg.find("model.backbone.depth"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model.num_layers=5"}); });  // cross-field: num_refines has 6
  EXPECT_NE(msg.find("num_refines"), std::string::npos) << msg;
}

TEST(Config, RangeErrorsReadAsAPersonWritesThem) {
  // positive() is bounded below by the smallest double: it reads "> 0", not "[2.2250738585072014e-308, inf]"
  std::string msg = error_of([] { load_config("", {"train.lr=0"}); });
  EXPECT_NE(msg.find("config key 'train.lr': value 0 is out of range: must be > 0"), std::string::npos) << msg;
  EXPECT_EQ(msg.find("e-308"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"seed=-3"}); });
  EXPECT_NE(msg.find("value -3 is out of range: must be >= 0"), std::string::npos) << msg;
  msg = error_of([] { load_config("", {"model.num_refines=[1,2,3,4,0,6]"}); });
  EXPECT_NE(msg.find("model.num_refines[4]"), std::string::npos) << msg;
  EXPECT_EQ(cfg::bounds_text(cfg::positive()), "> 0");
  EXPECT_EQ(cfg::bounds_text(cfg::at_least(0)), ">= 0");
  EXPECT_EQ(cfg::bounds_text(cfg::between(0, 1)), "[0, 1]");
  EXPECT_EQ(cfg::bounds_text(cfg::between(0.01, 1e6)), "[0.01, 1000000]");
  EXPECT_EQ(cfg::bounds_text({-std::numeric_limits<double>::infinity(), 4}), "<= 4");
  EXPECT_EQ(cfg::bounds_text({std::numeric_limits<double>::min(), 1}), "(0, 1]");
  // the reference lists the same notation
  const std::string md = config_reference_markdown();
  EXPECT_NE(md.find("| `train.lr` | float | `0.0002` | > 0 |"), std::string::npos);
  EXPECT_EQ(md.find("e-308"), std::string::npos);
}

TEST(Config, EveryErrorOfAFileIsReportedAtOnceInLineOrder) {
  TempDir d;
  write_file(d / "many.yaml",
             "train:\n"
             "  lr: -1\n"            // line 2: range
             "  epochz: 3\n"         // line 3: unknown key
             "model:\n"
             "  num_layers: six\n"   // line 5: type
             "  dropout: 2\n"        // line 6: range
             "  level_weight_pairing: papr\n");  // line 7: choice
  const std::string msg = error_of([&] { load_config(d / "many.yaml"); });
  EXPECT_EQ(msg.rfind("5 errors in the configuration:", 0), 0u) << msg;
  std::vector<size_t> at;
  for (const char* line : {"many.yaml:2: config key 'train.lr': value -1", "many.yaml:3: config key 'train.epochz': "
                           "unknown key (value '3'); did you mean 'train.epochs'?",
                           "many.yaml:5: config key 'model.num_layers': expected int, got 'six'",
                           "many.yaml:6: config key 'model.dropout': value 2", "many.yaml:7: config key "
                           "'model.level_weight_pairing': 'papr' is not one of"}) {
    at.push_back(msg.find(line));
    EXPECT_NE(at.back(), std::string::npos) << line << "\n" << msg;
  }
  EXPECT_TRUE(std::is_sorted(at.begin(), at.end())) << "not in line order:\n" << msg;
  EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 5) << msg;  // the count line + one line per error

  // a failed key does not also report the cross-field checks of its section against the defaults it kept
  write_file(d / "one.yaml", "model:\n  num_refines: [1, x, 3]\n  num_layers: 3\n");
  const std::string one = error_of([&] { load_config(d / "one.yaml"); });
  EXPECT_EQ(std::count(one.begin(), one.end(), '\n'), 0) << one;
  EXPECT_NE(one.find("one.yaml:2: config key 'model.num_refines': element 1"), std::string::npos) << one;

  // cross-field (validate) errors name the file and line of their key too; --set errors come after the file's
  write_file(d / "cross.yaml", "model:\n  num_layers: 5\n");
  const std::string cross = error_of([&] { load_config(d / "cross.yaml", {"train.lrr=1"}); });
  const size_t file_err = cross.find("cross.yaml:"), set_err = cross.find("--set train.lrr=1");
  EXPECT_NE(cross.find("2 errors in the configuration:"), std::string::npos) << cross;
  EXPECT_NE(file_err, std::string::npos) << cross;
  EXPECT_NE(cross.find("num_refines"), std::string::npos) << cross;
  EXPECT_LT(file_err, set_err) << cross;
}

TEST(Config, MissingAndCyclicBases) {
  TempDir d;
  write_file(d / "a.yaml", "_base_: nothere.yaml\n");
  std::string msg = error_of([&] { load_config(d / "a.yaml"); });
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
  EXPECT_NE(msg.find("nothere.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("a.yaml:1"), std::string::npos) << msg;

  write_file(d / "p.yaml", "_base_: q.yaml\n");
  write_file(d / "q.yaml", "_base_: [p.yaml]\n");
  msg = error_of([&] { load_config(d / "p.yaml"); });
  EXPECT_NE(msg.find("cyclic"), std::string::npos) << msg;

  msg = error_of([&] { load_config(d / "absent.yaml"); });
  EXPECT_NE(msg.find("config file not found"), std::string::npos) << msg;

  write_file(d / "bad.yaml", "model: [unclosed\n");
  msg = error_of([&] { load_config(d / "bad.yaml"); });
  EXPECT_NE(msg.find("malformed YAML"), std::string::npos) << msg;
}

TEST(Config, ResolvedYamlRoundTripsExactly) {
  Config c = load_config("", {"train.lr=0.1", "model.pc_range=[-50,-50,-2,50,50,6.4]", "work_dir=a b:c"});
  std::string y = to_yaml(c);
  Config back = config_from_yaml_text(y, "embedded");
  EXPECT_EQ(to_yaml(back), y);
  EXPECT_DOUBLE_EQ(back.train.lr, 0.1);
  EXPECT_EQ(back.work_dir, "a b:c");
  EXPECT_NE(y.find("lr: 0.1\n"), std::string::npos) << y;
  EXPECT_EQ(config_hash(c), config_hash(back));
  EXPECT_NE(config_hash(c), config_hash(load_config("")));
}

TEST(Config, ReferenceListsEveryKey) {
  std::string md = config_reference_markdown();
  EXPECT_NE(md.find("`model.backbone.depth`"), std::string::npos);
  EXPECT_NE(md.find("`train.loss.cls_weights`"), std::string::npos);
  EXPECT_NE(md.find("`seed`"), std::string::npos);
}

TEST(Config, DocsFileIsInSyncWithSchema) {
  const std::string path = std::string(SW_SOURCE_DIR) + "/docs/config.md";
  ASSERT_TRUE(test::fs::exists(path)) << path << " is missing; run `sparseworld config docs > docs/config.md`";
  EXPECT_EQ(test::read_file(path), config_reference_markdown())
      << "docs/config.md is stale; regenerate with `sparseworld config docs > docs/config.md`";
}

TEST(Config, ShippedConfigsAllLoad) {
  for (const auto& e : test::fs::recursive_directory_iterator(std::string(SW_SOURCE_DIR) + "/configs")) {
    if (e.path().extension() != ".yaml") continue;
    if (e.path().parent_path().filename() == "variants" || e.path().parent_path().filename() == "ablations")
      continue;  // overlays are checked on top of a full config below
    EXPECT_NO_THROW(load_config(e.path().string())) << e.path();
  }
}

TEST(Config, TinyConfigTrainsAtItsTestScale) {
  // configs/tiny.yaml resizes its training images around the test scale of its own camera and input sizes (the
  // reference's absolute range is for 1600 x 900), so train has nothing to warn about and needs no opt-out
  const Config tiny = load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml");
  const auto& a = tiny.data.augment;
  // the test transform's scale, r_test = max(in_h / H, in_w / W) (docs/data-eval.md §3.2): 0.727 for 198 x 352 -> 96 x 256
  const double r_test = std::max(static_cast<double>(tiny.data.input_size[0]) / tiny.data.source_size[0],
                                 static_cast<double>(tiny.data.input_size[1]) / tiny.data.source_size[1]);
  EXPECT_NEAR(r_test, 256.0 / 352.0, 1e-12);
  EXPECT_LE(a.resize_lim[0], r_test);
  EXPECT_GE(a.resize_lim[1], r_test);
  EXPECT_FALSE(a.resize_lim_mismatch_ok);
  EXPECT_FALSE(load_config("").data.augment.resize_lim_mismatch_ok);
}

TEST(Config, OverlaysStackOnTopOfAFullConfig) {
  const std::string dir = std::string(SW_SOURCE_DIR) + "/configs/";
  for (const char* sub : {"variants", "ablations"}) {
    for (const auto& e : test::fs::directory_iterator(dir + sub)) {
      if (e.path().extension() != ".yaml") continue;
      EXPECT_NO_THROW(load_config(std::vector<std::string>{dir + "sparseworld_r50_704x256.yaml", e.path().string()}))
          << e.path();
    }
  }
  Config paper = load_config(std::vector<std::string>{dir + "sparseworld_r50_704x256.yaml", dir + "variants/paper.yaml"});
  EXPECT_EQ(paper.model.level_weight_pairing, LevelWeightPairing::kPaper);
  EXPECT_EQ(paper.train.loss.chamfer, PointLoss::kSquaredL2);
  EXPECT_EQ(paper.model.num_query, 720);  // untouched keys keep the base value
  Config abl = load_config(std::vector<std::string>{dir + "tiny.yaml", dir + "ablations/no_adaptive_scaling.yaml"});
  EXPECT_FALSE(abl.model.adaptive_scaling);
  EXPECT_EQ(abl.model.backbone.depth, 18);
}

}  // namespace
}  // namespace sw
