// `sparseworld import --in FILE --out CKPT [--config C] [--set k=v]`: turn the authors' checkpoint (first
// converted with scripts/convert_reference_checkpoint.py) into a sparseworld checkpoint of the configured model.
#include <spdlog/spdlog.h>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "models/reference_names.h"
#include "models/sparse_world.h"
#include "io/checkpoint_file.h"

namespace {

sw::cli::Register register_import{
    {"import", "Import the reference (authors') checkpoint converted by scripts/convert_reference_checkpoint.py",
     [](CLI::App& app) -> std::function<int()> {
       auto cfg = std::make_shared<sw::cli::ConfigOptions>();
       auto in = std::make_shared<std::string>();
       auto out = std::make_shared<std::string>();
       cfg->add_to(app, /*required=*/false);
       app.add_option("--in", *in, "converted reference state (output of convert_reference_checkpoint.py)")->required();
       app.add_option("--out", *out, "sparseworld checkpoint to write")->required();
       return [cfg, in, out]() {
         sw::Config c = sw::load_config(cfg->paths, cfg->overrides);  // default: the paper model
         sw::SparseWorld model(c.model, c.data.input_size[0], c.data.input_size[1]);
         const auto state = sw::read_reference_state_file(*in);
         const auto report = sw::import_reference_state(*model, state);
         if (!report.missing.empty()) {
           std::string list;
           for (size_t i = 0; i < report.missing.size() && i < 10; ++i) list += "\n  " + report.missing[i];
           SW_THROW(sw::DataError, "'", *in, "' lacks ", report.missing.size(), " tensors of the model:", list,
                    report.missing.size() > 10 ? "\n  ..." : "");
         }
         sw::CheckpointWriter w;
         w.put_module("model/", *model);
         w.put("meta/config_yaml", sw::to_yaml(c));
         w.put("meta/tass_counts", model->num_stamps_all.clone());  // TASS statistics M of the reference run
         w.put("meta/imported_from", *in);
         w.commit(*out);
         spdlog::info("import: {} tensors loaded, {} ignored ({}), wrote {}", report.loaded, report.ignored.size(),
                      report.ignored.empty() ? std::string("-") : report.ignored.front(), *out);
         return 0;
       };
     }}};

}  // namespace
