// `sparseworld bench --mode loader` (bench/loader_bench.h) on a small synthetic dataset: what it times and reports,
// including the side-by-side resize and GT point-set timings and the --scalar-resize / --reference-gt switches.
#include <torch/torch.h>

#include "config/config.h"
#include "data/image.h"
#include "bench/loader_bench.h"
#include "test_util.h"
#include "train/train_fixtures.h"

namespace sw {
namespace {

struct LoaderBenchRun {
  LoaderBenchResult r;
  std::string json;
};

LoaderBenchRun run(bool scalar_resize, bool train, bool reference_gt = false) {
  Config c = load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml",
                         {"data.dataroot=" + test::small_synth_dataset(), "data.source_size=[54,96]",
                          "data.input_size=[32,64]", "data.augment.photometric=true"});  // jitter timed too
  TemporalOptions t;
  t.num_frames = static_cast<int>(c.model.num_frames);
  t.num_future = static_cast<int>(c.model.num_future_frames());
  LoaderBenchOptions o;
  o.workers = 2;
  o.samples = 6;
  o.warmup = 1;
  o.train = train;
  o.scalar_resize = scalar_resize;
  o.reference_gt = reference_gt;
  LoaderBenchRun out;
  out.r = run_loader_bench(c.data, t, o);
  out.json = loader_bench_json(out.r, config_hash(c));
  return out;
}

TEST(LoaderBench, TimesWholeEpochsAndReportsBothResizePaths) {
  LoaderBenchRun a = run(false, true);
  EXPECT_EQ(a.r.dataset_samples, 4);          // 2 scenes x 2 temporal samples
  EXPECT_EQ(a.r.samples, 8);                  // whole epochs: 2 x 4 >= 6
  EXPECT_EQ(a.r.images_per_sample, 18);       // 3 frames x 6 cameras
  EXPECT_EQ(a.r.src_w, 96);
  EXPECT_TRUE(a.r.gt && a.r.gt_points);       // training transform with GT: the workers build the point sets
  EXPECT_GT(a.r.samples_per_cpu_second, 0);
  EXPECT_NEAR(a.r.extrapolated_samples_per_second, 16 * a.r.samples_per_cpu_second, 1e-9);
  EXPECT_GT(a.r.resize_ms_scalar, 0);
  EXPECT_GT(a.r.resize_ms_vector, 0);
  EXPECT_EQ(a.r.vector_resize, __builtin_cpu_supports("avx2") != 0);
  for (const char* k : {"\"samples_per_cpu_second\"", "\"vector_resize\"", "\"decode_resize_ms_per_image_scalar\"",
                        "\"decode_resize_ms_per_image_vector\"", "\"photometric_ms_per_image\""})
    EXPECT_NE(a.json.find(k), std::string::npos) << k << " missing in\n" << a.json;
  // the GT point sets timed both ways on the first sample, and the labels.npz read
  EXPECT_FALSE(a.r.reference_gt);
  EXPECT_GT(a.r.gt_points_ms_reference, 0);
  EXPECT_GT(a.r.gt_points_ms, 0);
  EXPECT_GT(a.r.occ_read_ms, 0);
  EXPECT_GT(a.r.peak_rss_mb, 10);
  for (const char* k : {"\"gt_points_ms_per_sample_reference\"", "\"gt_points_ms_per_sample\"",
                        "\"occ_read_ms_per_sample\"", "\"reference_gt_points\": false", "\"malloc_tuning\"",
                        "\"peak_rss_mb\""})
    EXPECT_NE(a.json.find(k), std::string::npos) << k << " missing in\n" << a.json;

  LoaderBenchRun g = run(false, true, /*reference_gt=*/true);  // --reference-gt: the epochs on the tensor version
  EXPECT_TRUE(g.r.reference_gt && g.r.gt_points);
  EXPECT_NE(g.json.find("\"reference_gt_points\": true"), std::string::npos) << g.json;

  LoaderBenchRun s = run(true, false);  // --scalar-resize, test transform
  EXPECT_FALSE(s.r.vector_resize);
  EXPECT_FALSE(s.r.gt_points);
  EXPECT_NE(s.json.find("\"vector_resize\": false"), std::string::npos) << s.json;
  EXPECT_EQ(s.json.find("photometric_ms_per_image"), std::string::npos);  // no jitter in the test transform
}

}  // namespace
}  // namespace sw
