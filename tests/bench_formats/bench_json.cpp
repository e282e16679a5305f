// Our JSON reader against two libraries on nuScenes tables (docs/architecture.md, "File formats"): for each table
// file, the time to read every record and visit its top-level fields (count the numbers, add up the string
// lengths: the work the table loader does before it builds its index), with
//   ours        json::for_each_element (io/json.h; mmap, one record at a time; what NuScenesTables::load uses)
//   nlohmann    nlohmann::json::parse of the whole file, then a walk of the array
//   simdjson    simdjson::dom::parser::load, then a walk of the array (the whole document on demand in one pass)
// Each reader runs `--repeats` times per file; the table gives its first call (what a loader that reads each table
// once pays, allocations and page faults of the reader's buffers included) and its best call; the counts must agree.
// Usage: bench_json DIR [--repeats N] [--only ours|nlohmann|simdjson]
//   DIR holds *.json (e.g. scripts/gen_trainval_tables.py's v1.0-trainval); --only runs one reader, so that the
//   peak RSS printed at the end is that reader's.
#include <sys/resource.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <nlohmann/json.hpp>
#include <simdjson.h>
#include <string>
#include <vector>

#include "io/json.h"

#define SW_STR2(x) #x
#define SW_STR(x) SW_STR2(x)

namespace {

struct Sums {
  size_t numbers = 0;  // numeric fields (the same count whatever order a reader keeps the fields in)
  size_t chars = 0;    // total length of the string fields
  size_t records = 0;
  bool operator==(const Sums& o) const { return numbers == o.numbers && chars == o.chars && records == o.records; }
};

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

Sums ours(const std::string& path) {
  Sums s;
  sw::json::for_each_element(path, [&](const sw::json::Value& v, size_t) {
    ++s.records;
    for (const auto& [k, f] : v.members) {
      if (f.type == sw::json::Type::String) s.chars += f.str.size();
      else if (f.type == sw::json::Type::Number) ++s.numbers;
    }
  });
  return s;
}

Sums with_nlohmann(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  const nlohmann::json doc = nlohmann::json::parse(in);
  Sums s;
  for (const auto& rec : doc) {
    ++s.records;
    for (auto it = rec.begin(); it != rec.end(); ++it) {
      if (it->is_string()) s.chars += it->get_ref<const std::string&>().size();
      else if (it->is_number()) ++s.numbers;
    }
  }
  return s;
}

Sums with_simdjson(const std::string& path) {
  static simdjson::dom::parser parser;  // reused, as a loader would
  simdjson::dom::element doc = parser.load(path);
  Sums s;
  for (simdjson::dom::element rec : doc.get_array()) {
    ++s.records;
    for (auto field : rec.get_object()) {
      if (field.value.is_string()) s.chars += std::string_view(field.value.get_string()).size();
      else if (field.value.is_number()) ++s.numbers;
    }
  }
  return s;
}

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_json DIR [--repeats N]\n");
    return 2;
  }
  const std::string dir = argv[1];
  int repeats = 3;
  std::string only;
  for (int i = 2; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--repeats") repeats = std::stoi(argv[i + 1]);
    if (std::string(argv[i]) == "--only") only = argv[i + 1];
  }
  const char* names[3] = {"ours", "nlohmann", "simdjson"};
  utsname u{};
  uname(&u);
  std::printf("machine: %s %s, %ld cores; readers: ours (io/json.h), nlohmann-json %d.%d.%d, simdjson %s (%s)\n",
              u.nodename, u.machine, sysconf(_SC_NPROCESSORS_ONLN), NLOHMANN_JSON_VERSION_MAJOR,
              NLOHMANN_JSON_VERSION_MINOR, NLOHMANN_JSON_VERSION_PATCH, SW_STR(SIMDJSON_VERSION),
              simdjson::get_active_implementation()->name().c_str());
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::printf("| table | MB | records | ours s first / best | nlohmann s first / best | simdjson s first / best | "
              "ours MB/s best | nlohmann MB/s best | simdjson MB/s best |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  double total_mb = 0, t_total[3] = {0, 0, 0}, t_first[3] = {0, 0, 0};
  const std::function<Sums(const std::string&)> readers[3] = {ours, with_nlohmann, with_simdjson};
  for (const auto& f : files) {
    const double mb = static_cast<double>(std::filesystem::file_size(f)) / 1e6;
    if (mb < 1) continue;  // the small tables say nothing about speed
    double best[3], first[3] = {0, 0, 0};
    Sums sums[3];
    for (int r = 0; r < 3; ++r) {
      best[r] = 1e30;
      if (!only.empty() && only != names[r]) {
        sums[r] = Sums{};
        continue;
      }
      for (int k = 0; k < repeats; ++k) {
        const double t0 = now();
        sums[r] = readers[r](f.string());
        best[r] = std::min(best[r], now() - t0);
        if (k == 0) first[r] = best[r];
      }
      t_total[r] += best[r];
      t_first[r] += first[r];
    }
    if (only.empty() && (!(sums[0] == sums[1]) || !(sums[0] == sums[2]))) {
      std::fprintf(stderr, "%s: the readers disagree (records %zu / %zu / %zu, string bytes %zu / %zu / %zu)\n",
                   f.filename().c_str(), sums[0].records, sums[1].records, sums[2].records, sums[0].chars,
                   sums[1].chars, sums[2].chars);
      return 1;
    }
    total_mb += mb;
    std::printf("| %s | %.1f | %zu | %.3f / %.3f | %.3f / %.3f | %.3f / %.3f | %.0f | %.0f | %.0f |\n",
                f.filename().c_str(), mb, sums[0].records, first[0], best[0], first[1], best[1], first[2], best[2],
                mb / best[0], mb / best[1], mb / best[2]);
  }
  std::printf("| all (>= 1 MB) | %.1f | | %.3f / %.3f | %.3f / %.3f | %.3f / %.3f | %.0f | %.0f | %.0f |\n", total_mb,
              t_first[0], t_total[0], t_first[1], t_total[1], t_first[2], t_total[2], total_mb / t_total[0],
              total_mb / t_total[1], total_mb / t_total[2]);
  std::printf("peak RSS of the process (%s): %.0f MB\n", only.empty() ? "all three readers" : only.c_str(), peak_rss_mb());
  return 0;
}
