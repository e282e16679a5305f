#include "train/checkpoint.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "core/error.h"
#include "core/strings.h"
#include "io/json.h"
#include "io/json_writer.h"
#include "io/atomic_file.h"
#include "train/evaluator.h"

namespace sw {
namespace fs = std::filesystem;

CheckpointManager::CheckpointManager(std::string dir, int64_t keep_last) : dir_(std::move(dir)), keep_last_(keep_last) {}

std::string CheckpointManager::epoch_path(int64_t epoch) const {
  return (fs::path(dir_) / ("epoch_" + std::to_string(epoch) + ".pt")).string();
}

std::string CheckpointManager::latest_path() const { return (fs::path(dir_) / "latest.pt").string(); }
std::string CheckpointManager::best_path() const { return (fs::path(dir_) / "best.pt").string(); }

std::vector<int64_t> CheckpointManager::epochs_on_disk() const {
  std::vector<int64_t> out;
  std::error_code ec;
  if (!fs::exists(dir_, ec)) return out;
  static const std::regex re("epoch_([0-9]+)\\.pt");
  for (const auto& e : fs::directory_iterator(dir_)) {
    std::smatch m;
    const std::string name = e.path().filename().string();
    if (std::regex_match(name, m, re)) out.push_back(std::stoll(m[1]));
  }
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

/// Make `alias` name the file `target` (same folder) atomically: built under a temporary name, then renamed
/// over the old alias, so a reader always finds the old or the new one.
void publish_alias(const fs::path& target, const fs::path& alias, bool symbolic) {
  const fs::path tmp = temporary_sibling(alias);
  std::error_code ec;
  fs::remove(tmp, ec);
  ec.clear();
  if (symbolic) fs::create_symlink(target.filename(), tmp, ec);  // relative: the folder can be moved
  if (!symbolic || ec) {
    ec.clear();
    fs::create_hard_link(target, tmp, ec);
  }
  if (ec) {  // a file system without links
    ec.clear();
    fs::copy_file(target, tmp, ec);
    if (!ec) fsync_path(tmp.string(), false);
  }
  if (ec) SW_THROW(Error, "cannot make ", alias.string(), " for ", target.string(), ": ", ec.message());
  move_into_place(tmp, alias, "the link");
}

}  // namespace

void CheckpointManager::on_saved(int64_t epoch) {
  std::vector<int64_t> others;
  for (int64_t e : epochs_on_disk())
    if (e != epoch) others.push_back(e);
  // the new file counts towards keep_last; the oldest others go (by number: a run resumed from an older
  // checkpoint can leave higher numbers behind, which latest.pt no longer names)
  while (!others.empty() && static_cast<int64_t>(others.size()) + 1 > keep_last_) {
    std::error_code ec;
    fs::remove(epoch_path(others.front()), ec);
    others.erase(others.begin());
  }
  publish_alias(epoch_path(epoch), latest_path(), /*symbolic=*/true);
  std::error_code ec;
  fs::remove(fs::path(dir_) / "latest.txt", ec);  // the marker of older versions, replaced by latest.pt
}

std::string CheckpointManager::latest() const {
  std::error_code ec;
  const fs::path link(latest_path());
  if (fs::is_symlink(link, ec)) {
    const fs::path target = fs::read_symlink(link, ec);
    if (!ec) {
      const fs::path full = target.is_absolute() ? target : link.parent_path() / target;
      if (fs::is_regular_file(full, ec)) return full.string();
    }
  }
  auto epochs = epochs_on_disk();
  return epochs.empty() ? std::string() : epoch_path(epochs.back());
}

std::optional<BestRecord> CheckpointManager::best() const {
  const std::string path = (fs::path(dir_) / "best.json").string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  try {
    json::Document doc = json::Document::from_file(path);
    const json::Value& v = doc.root();
    const json::Value* metric = v.find("metric");
    const json::Value* value = v.find("value");
    const json::Value* higher = v.find("higher_is_better");
    const json::Value* epoch = v.find("epoch");
    if (!metric || metric->type != json::Type::String || !value || value->type != json::Type::Number || !higher ||
        higher->type != json::Type::Bool || !epoch || epoch->type != json::Type::Number)
      return std::nullopt;
    BestRecord r;
    r.metric = std::string(metric->str);
    r.value = value->number;
    r.higher_is_better = higher->boolean;
    r.epoch = static_cast<int64_t>(epoch->number);
    // the value is in metrics.json's unit for the metric (percent for the scores); a file without "unit" is
    // from before that and holds the scores as fractions, converted here so a resumed run compares like with like
    const json::Value* unit = v.find("unit");
    if (!unit) {
      r.value = eval_metric_in_report_units(r.metric, r.value);
    } else if (unit->type != json::Type::String || std::string(unit->str) != eval_metric_unit(r.metric)) {
      return std::nullopt;  // a unit this version does not write for the metric: start over
    }
    return r;
  } catch (const Error&) {
    return std::nullopt;  // unreadable: the next evaluation writes a fresh one
  }
}

bool CheckpointManager::update_best(int64_t epoch, const std::string& metric, double value, bool higher_is_better) {
  if (!std::isfinite(value)) return false;
  std::error_code ec;
  const auto prev = best();
  if (prev && prev->metric == metric && prev->higher_is_better == higher_is_better && fs::exists(best_path(), ec)) {
    const bool better = higher_is_better ? value > prev->value : value < prev->value;
    if (!better) return false;
  }
  publish_alias(epoch_path(epoch), best_path(), /*symbolic=*/false);
  json::Writer w;
  w.begin_object(json::Writer::Layout::kInline).member("metric", metric).key("value").number(value);
  w.member("unit", eval_metric_unit(metric)).member("higher_is_better", higher_is_better).member("epoch", epoch);
  w.member("checkpoint", fs::path(epoch_path(epoch)).filename().string());
  write_text_atomically(fs::path(dir_) / "best.json", w.end_object().str() + "\n");
  return true;
}

}  // namespace sw
