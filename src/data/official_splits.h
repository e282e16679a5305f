// The official nuScenes scene lists (train, val, test, mini_train, mini_val), compiled into the program from
// configs/splits/*.txt (nuscenes-devkit utils/splits.py), so that a split name resolves without the source tree
// (docs/data-eval.md §1.3).
#pragma once

#include <string>

namespace sw {

// The text of configs/splits/<name>.txt as it was at build time, or nullptr when `name` is not an official split.
const char* official_split_list(const std::string& name);

}  // namespace sw
