// The deployment examples and commands are exercised: examples/cpp/run_exported.cpp is compiled into this
// binary (its main() left out) and run on an exported module; examples/python/run_exported.py and
// scripts/export_onnx.py run with the Python that has torch; `sparseworld export --verify` runs end to end.
#define SW_EXAMPLE_NO_MAIN
#include "../../examples/cpp/run_exported.cpp"

#include <sstream>

#include "deploy_test_util.h"
#include "test_util.h"
#include "io/checkpoint_file.h"

namespace sw {
namespace {

std::string saved_module(const test::TempDir& dir) {
  const std::string path = dir / "model.pt";
  save_exported(test::exported().module, path);
  return path;
}

TEST(Examples, CppExampleRunsTheExportedModule) {
  test::TempDir dir;
  const std::string path = saved_module(dir);
  std::vector<std::string> args{"run_exported", path, "cpu"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  std::ostringstream os;
  ASSERT_EQ(run_exported(static_cast<int>(argv.size()), argv.data(), os), 0);
  const std::string out = os.str();
  EXPECT_NE(out.find("occupancy [1, 7, 100, 100, 8] unsigned char, trajectory [1, 6, 2]"), std::string::npos) << out;
  EXPECT_NE(out.find("horizon 6 (+3 s)"), std::string::npos) << out;
}

TEST(Examples, CppExampleBuildsStandalone) {
  if (!std::getenv("SW_TEST_EXAMPLE_BUILD"))
    GTEST_SKIP() << "set SW_TEST_EXAMPLE_BUILD=1 to configure and build examples/cpp with CMake (about a minute)";
  test::TempDir dir;
  const std::string path = saved_module(dir);
  const std::string src = std::string(SW_SOURCE_DIR) + "/examples/cpp";
  auto r = test::run("cmake -S " + src + " -B " + (dir / "build") + " > /dev/null && cmake --build " + (dir / "build") +
                     " > /dev/null && " + (dir / "build/run_exported") + " " + path + " cpu");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("horizon 6"), std::string::npos) << r.output;
}

TEST(Examples, PythonExampleRunsTheExportedModule) {
  const std::string py = test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no Python with torch (" << SW_PYTHON << ")";
  test::TempDir dir;
  const std::string path = saved_module(dir);
  auto r = test::run(py + " " + std::string(SW_SOURCE_DIR) + "/examples/python/run_exported.py " + path + " cpu");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("occupancy (1, 7, 100, 100, 8) torch.uint8 trajectory (1, 6, 2)"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("horizon 6 (+3.0 s)"), std::string::npos) << r.output;
}

TEST(Examples, ExportCommandVerifies) {
  if (!test::fs::exists(test::sw_bin())) GTEST_SKIP() << "the sparseworld program is not built (" << test::sw_bin() << ")";
  test::TempDir dir;
  auto& e = test::exported();
  CheckpointWriter w;
  w.put_module("model/", *e.model);
  w.commit(dir / "ckpt.pt");
  // the tiny config's model at the full Occ3D grid (0.4 m, 200 x 200 x 16)
  const std::string cmd = test::sw_bin() + " export" + test::deploy_cli_config({}, true) + " --checkpoint " + (dir / "ckpt.pt") +
                          " --out " + (dir / "m.pt") + " --verify --save-io " + (dir / "io.pt");
  auto r = test::run(cmd);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("export --verify: 0 of 4480000 labels differ"), std::string::npos) << r.output;
  auto m = torch::jit::load(dir / "m.pt");
  EXPECT_EQ(m.attr("config_hash").toStringRef(), config_hash(test::deploy_config({}, true)));
  const std::string py = test::python_with_torch();
  if (py.empty()) return;
  auto p = test::run(py + " " + std::string(SW_SOURCE_DIR) + "/tests/python/check_exported.py " + (dir / "m.pt") + " " +
                     (dir / "io.pt"));
  EXPECT_EQ(p.code, 0) << p.output;
}

}  // namespace
}  // namespace sw
