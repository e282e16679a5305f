// Which BLAS serves LibTorch's CPU matrix products (core/blas.h): the library named from its path, and the
// program reporting the one the dynamic loader gave it, the reference implementation included.
#include <gtest/gtest.h>

#include <string>

#include "core/blas.h"
#include "test_util.h"

namespace sw {
namespace {

TEST(Blas, ClassifiesLibrariesByTheirResolvedPath) {
  const BlasInfo netlib = classify_blas_library("/usr/lib/x86_64-linux-gnu/blas/libblas.so.3.11.0");
  EXPECT_TRUE(netlib.reference);
  EXPECT_EQ(netlib.name, "reference BLAS (netlib)");
  EXPECT_EQ(netlib.library, "/usr/lib/x86_64-linux-gnu/blas/libblas.so.3.11.0");
  const BlasInfo openmp = classify_blas_library("/usr/lib/x86_64-linux-gnu/openblas-openmp/libblas.so.3");
  EXPECT_FALSE(openmp.reference);
  EXPECT_EQ(openmp.name, "OpenBLAS");
  EXPECT_EQ(classify_blas_library("/usr/lib/x86_64-linux-gnu/openblas-pthread/libopenblasp-r0.3.21.so").name,
            "OpenBLAS");
  EXPECT_EQ(classify_blas_library("/opt/intel/oneapi/mkl/lib/libmkl_rt.so.2").name, "MKL");
  EXPECT_EQ(classify_blas_library("/usr/lib/x86_64-linux-gnu/blis-openmp/libblas.so.3").name, "BLIS");
  EXPECT_EQ(classify_blas_library("/usr/lib/x86_64-linux-gnu/atlas/libblas.so.3").name, "ATLAS");
  EXPECT_EQ(classify_blas_library("/site-packages/torch/lib/libtorch_cpu.so").name, "built into LibTorch");
  // a libblas.so outside a blas/ folder is not assumed to be the reference one
  const BlasInfo other = classify_blas_library("/opt/vendor/lib/libblas.so.3");
  EXPECT_FALSE(other.reference);
  EXPECT_EQ(other.name, "unrecognised BLAS libblas.so.3");
}

/// Debian's and Ubuntu's folder of the netlib reference libblas.so.3, or "" when it is not installed.
std::string netlib_dir() {
  for (const char* d : {"/usr/lib/x86_64-linux-gnu/blas", "/usr/lib/aarch64-linux-gnu/blas"})
    if (test::fs::exists(std::string(d) + "/libblas.so.3")) return d;
  return "";
}

TEST(Blas, TheProgramNamesTheLibraryTheLoaderGaveIt) {
  SW_REQUIRE_CLI();
  const std::string dir = netlib_dir();
  if (dir.empty()) GTEST_SKIP() << "no Debian/Ubuntu netlib libblas.so.3 on this machine (package libblas3)";
  // the alternatives link that the program's libblas.so.3 resolves to, read independently of the program
  std::error_code ec;
  const auto system_blas = test::fs::canonical(test::fs::path(dir).parent_path() / "libblas.so.3", ec);
  const auto plain = test::run(test::sw_bin() + " --version");
  ASSERT_EQ(plain.code, 0) << plain.output;
  ASSERT_NE(plain.output.find("CPU BLAS "), std::string::npos) << plain.output;
  if (!ec) {
    const bool system_is_reference = system_blas.parent_path().filename() == "blas";
    EXPECT_EQ(plain.output.find("reference BLAS (netlib)") != std::string::npos, system_is_reference)
        << plain.output << " (libblas.so.3 -> " << system_blas << ")";
  }

  // the reference library put first on the search path: named, and warned about by a command that computes
  const std::string env = "LD_LIBRARY_PATH=" + dir + " ";
  const auto forced = test::run(env + test::sw_bin() + " --version");
  ASSERT_EQ(forced.code, 0) << forced.output;
  EXPECT_NE(forced.output.find("CPU BLAS reference BLAS (netlib)"), std::string::npos) << forced.output;
  test::TempDir tmp;
  const auto eval = test::run(env + test::sw_bin() + " eval --config " + SW_SOURCE_DIR + "/configs/tiny.yaml" +
                              " --checkpoint " + tmp / "missing.pt" + " --out " + tmp / "ev" + " --device cpu");
  EXPECT_EQ(eval.code, 1) << eval.output;  // the missing checkpoint
  EXPECT_NE(eval.output.find("run on the reference BLAS"), std::string::npos) << eval.output;
  EXPECT_NE(eval.output.find("libopenblas0-openmp"), std::string::npos) << eval.output;
  const auto word = test::run(test::sw_bin() + " eval --config " + std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml" +
                              " --checkpoint " + tmp / "missing.pt" + " --out " + tmp / "ev" + " --device gpu");
  EXPECT_EQ(word.code, 2) << word.output;  // eval reads --device like every command
  EXPECT_NE(word.output.find("--device must be cpu, cuda or auto, got 'gpu'"), std::string::npos) << word.output;
}

}  // namespace
}  // namespace sw
