// `sparseworld plot --log <work_dir>/metrics.jsonl --out curves.png`: learning curves as a PNG (OpenCV), the start
// of finetuning marked.
#ifdef SW_HAVE_OPENCV
#include <iostream>

#include "cli/registry.h"
#include "train/plot.h"

namespace {

struct PlotArgs {
  std::string log, out = "curves.png";
  sw::PlotOptions opts;
};

sw::cli::Register register_plot{{"plot", "Draw the learning curves of a training log (metrics.jsonl) to a PNG",
                       [](CLI::App& app) -> std::function<int()> {
                         auto a = std::make_shared<PlotArgs>();
                         app.add_option("--log", a->log, "the trainer's <work_dir>/metrics.jsonl")->required();
                         app.add_option("--out", a->out, "PNG to write")->capture_default_str();
                         app.add_option("--width", a->opts.width, "image width (px)")->capture_default_str()->check(
                             CLI::Range(400, 8000));
                         app.add_option("--smooth", a->opts.smooth, "moving-average window of the loss curves")
                             ->capture_default_str()
                             ->check(CLI::Range(1, 10000));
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

}  // namespace
#endif  // SW_HAVE_OPENCV
