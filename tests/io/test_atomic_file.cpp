// Replacing files in place (io/atomic_file.h): the new text or the old, never a part, and no temporary left over.
#include "io/atomic_file.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "test_util.h"

namespace sw {
namespace {

std::vector<std::string> names_in(const test::fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : test::fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

TEST(AtomicFile, WriteTextReplacesTheFileAndLeavesNoTemporary) {
  test::TempDir d;
  const auto p = d.path / "best.json";
  write_text_atomically(p, "{\"epoch\": 1}\n");
  write_text_atomically(p, "{\"epoch\": 2}\n");
  EXPECT_EQ(test::read_file(p.string()), "{\"epoch\": 2}\n");
  EXPECT_EQ(names_in(d.path), std::vector<std::string>{"best.json"});
}

TEST(AtomicFile, AFailedReplacementKeepsTheOldTargetAndRemovesTheTemporary) {
  test::TempDir d;
  // the target is a non-empty folder: rename(2) refuses to replace it
  const auto target = d.path / "config.yaml";
  test::fs::create_directories(target / "inside");
  try {
    write_text_atomically(target, "seed: 1\n");
    FAIL() << "expected sw::Error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("into place at " + target.string()), std::string::npos) << what;
  }
  EXPECT_TRUE(test::fs::is_directory(target / "inside"));
  EXPECT_EQ(names_in(d.path), std::vector<std::string>{"config.yaml"});
}

TEST(AtomicFile, MoveIntoPlaceReplacesAndNamesWhatFailed) {
  test::TempDir d;
  const auto target = d.path / "latest.pt";
  const auto tmp = temporary_sibling(target);
  EXPECT_EQ(tmp.parent_path(), d.path);
  EXPECT_EQ(tmp.filename().string().rfind("latest.pt.tmp.", 0), 0u);
  std::ofstream(target) << "old";
  std::ofstream(tmp) << "new";
  move_into_place(tmp, target, "checkpoint");
  EXPECT_EQ(test::read_file(target.string()), "new");
  EXPECT_FALSE(test::fs::exists(tmp));
  // a temporary that does not exist: the error names the kind of file and both paths
  try {
    move_into_place(tmp, target, "checkpoint");
    FAIL() << "expected sw::Error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cannot move checkpoint " + tmp.string() + " into place at " + target.string()),
              std::string::npos) << what;
  }
  EXPECT_EQ(test::read_file(target.string()), "new");
}

}  // namespace
}  // namespace sw
