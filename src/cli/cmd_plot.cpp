// `sparseworld plot --log <work_dir>/metrics.jsonl --out curves.png`: learning curves as a PNG (OpenCV), the start
// of finetuning marked. A build without OpenCV (the offline GPU build, docs/development.md) still has the command,
// which then says why it cannot draw instead of being an unknown word.
#include <iostream>
#include <memory>
#include <string>

#include "cli/registry.h"
#include "core/error.h"
#include "train/plot.h"  // declarations only: PlotOptions needs no OpenCV

namespace {

struct PlotArgs {
  std::string log, out = "curves.png";
  sw::PlotOptions opts;
};

/// The options are the same with and without OpenCV, so that a script written for one build runs on the other.
std::shared_ptr<PlotArgs> add_plot_options(CLI::App& app) {
  auto a = std::make_shared<PlotArgs>();
  app.add_option("--log", a->log, "the trainer's <work_dir>/metrics.jsonl")->required();
  app.add_option("--out", a->out, "PNG to write")->capture_default_str();
  app.add_option("--width", a->opts.width, "image width (px)")->capture_default_str()->check(CLI::Range(400, 8000));
  app.add_option("--smooth", a->opts.smooth, "moving-average window of the loss curves")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  return a;
}

#ifdef SW_HAVE_OPENCV
sw::cli::Register register_plot{{"plot", "Draw the learning curves of a training log (metrics.jsonl) to a PNG",
                                 [](CLI::App& app) -> std::function<int()> {
                                   auto a = add_plot_options(app);
                                   return [a]() {
                                     auto titles = sw::plot_learning_curves(a->log, a->out, a->opts);
                                     std::cout << "plot: wrote " << a->out << " (" << titles.size() << " panels:";
                                     for (const auto& t : titles) std::cout << " [" << t << "]";
                                     std::cout << ")";
                                     for (const auto& m : sw::read_phase_marks(a->log))
                                       if (m.major) std::cout << "; marked at step " << m.step << ": " << m.label;
                                     std::cout << "\n";
                                     return 0;
                                   };
                                 }}};

#else
sw::cli::Register register_plot{{"plot", "Draw the learning curves of a training log (metrics.jsonl) to a PNG "
                                         "(needs a build with OpenCV)",
                                 [](CLI::App& app) -> std::function<int()> {
                                   auto a = add_plot_options(app);
                                   return [a]() -> int {
                                     SW_THROW(sw::Error, "plot: this build has no OpenCV, which plot draws with; copy ",
                                              a->log, " to a machine with the CPU build and run sparseworld plot",
                                              " there");
                                   };
                                 }}};
#endif  // SW_HAVE_OPENCV

}  // namespace
