// Binary index cache: round trip equals the JSON parse; stale or corrupt caches are not used.
#include <filesystem>

#include "data/index_cache.h"
#include "data/temporal.h"
#include "data_fixtures.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

TEST(IndexCache, RoundTripAndInvalidation) {
  TempDir d;
  sw::test::write_tiny_tables(d / "v1.0-synth", 20);
  const std::string root = d.path.string();
  bool cached = true;
  NuScenesTables a = load_tables_cached(root, "v1.0-synth", true, "", &cached);
  EXPECT_FALSE(cached);
  ASSERT_TRUE(std::filesystem::exists(default_index_cache_path(root, "v1.0-synth")));
  NuScenesTables b = load_tables_cached(root, "v1.0-synth", true, "", &cached);
  EXPECT_TRUE(cached);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_EQ(b.find_sample("s7"), a.find_sample("s7"));
  EXPECT_EQ(b.find_scene_by_name("scene-0001"), 0);
  EXPECT_EQ(b.annotations.size(), a.annotations.size());
  EXPECT_EQ(b.sample_data_records_total, a.sample_data_records_total);
  EXPECT_EQ(b.category_of(b.annotations[4]), a.category_of(a.annotations[4]));
  TemporalSample sa = build_temporal_sample(a, a.find_sample("s8"), {});
  TemporalSample sb = build_temporal_sample(b, b.find_sample("s8"), {});
  for (size_t i = 0; i < sa.cameras.size(); ++i) {
    EXPECT_EQ(sa.cameras[i].ego2img, sb.cameras[i].ego2img);  // bit-identical
    EXPECT_EQ(sa.cameras[i].filename, sb.cameras[i].filename);
  }
  EXPECT_EQ(sa.ego_state, sb.ego_state);
  EXPECT_EQ(sa.boxes[2].size(), sb.boxes[2].size());

  // a changed table invalidates the cache
  sw::test::write_tiny_tables(d / "v1.0-synth", 21);
  NuScenesTables c = load_tables_cached(root, "v1.0-synth", true, "", &cached);
  EXPECT_FALSE(cached);
  EXPECT_EQ(c.samples.size(), 21u);
  // a corrupt cache is ignored (warning) and rewritten
  std::string cache = default_index_cache_path(root, "v1.0-synth");
  std::string bytes = sw::test::read_file(cache);
  sw::test::write_file(cache, bytes.substr(0, bytes.size() / 2));
  NuScenesTables e = load_tables_cached(root, "v1.0-synth", true, "", &cached);
  EXPECT_FALSE(cached);
  EXPECT_EQ(e.samples.size(), 21u);
  load_tables_cached(root, "v1.0-synth", true, "", &cached);
  EXPECT_TRUE(cached);
  // disabled
  load_tables_cached(root, "v1.0-synth", false, "", &cached);
  EXPECT_FALSE(cached);
}
