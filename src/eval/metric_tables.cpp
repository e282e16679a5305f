// Markdown / CSV result tables with their protocol header.
#include "eval/metric_tables.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "eval/occ_metrics.h"
#include "eval/plan_metrics.h"

namespace sw {

namespace {

std::string fmt(double v, double scale) {
  if (std::isnan(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.2f", v * scale);
  return buf;
}

std::string or_dash(const std::string& s) { return s.empty() ? "-" : s; }

struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

std::string markdown(const Table& t, const std::vector<std::pair<std::string, std::string>>& meta,
                     const std::string& title, const std::vector<std::string>& notes = {}) {
  std::ostringstream os;
  os << "### " << title << "\n\n";
  for (const auto& [k, v] : meta) os << "- " << k << ": " << v << "\n";
  os << "\n|";
  for (const auto& h : t.header) os << " " << h << " |";
  os << "\n|";
  for (size_t i = 0; i < t.header.size(); ++i) os << (i == 0 ? "---|" : "---:|");
  os << "\n";
  for (const auto& r : t.rows) {
    os << "|";
    for (const auto& c : r) os << " " << c << " |";
    os << "\n";
  }
  if (!notes.empty()) os << "\n";
  for (const auto& n : notes) os << n << "\n";
  return os.str();
}

std::string csv(const Table& t, const std::vector<std::pair<std::string, std::string>>& meta) {
  std::ostringstream os;
  for (const auto& [k, v] : meta) os << "# " << k << ": " << v << "\n";
  for (size_t i = 0; i < t.header.size(); ++i) os << (i ? "," : "") << t.header[i];
  os << "\n";
  for (const auto& r : t.rows) {
    for (size_t i = 0; i < r.size(); ++i) os << (i ? "," : "") << r[i];
    os << "\n";
  }
  return os.str();
}

std::vector<std::pair<std::string, std::string>> common_meta(const ReportInfo& info, const std::string& samples) {
  return {{"protocol", or_dash(info.protocol)},
          {"split", or_dash(info.split)},
          {"samples", samples},
          {"config", or_dash(info.config_hash)},
          {"checkpoint", or_dash(info.checkpoint)}};
}

bool has_future(const ForecastOccEvaluator& ev) {
  for (auto o : ev.offsets())
    if (o > 0) return true;
  return false;
}

Table occ_table(const ForecastOccEvaluator& ev, bool csv_names, const std::vector<OccBaseline>& baselines) {
  for (const auto& b : baselines)
    SW_CHECK(b.scores.offsets() == ev.offsets(), "occupancy table: baseline '", b.label,
             "' has other horizons than the model");
  Table t;
  const bool avg = has_future(ev);
  t.header.push_back(csv_names ? "metric" : "metric (%)");
  for (auto o : ev.offsets()) {
    t.header.push_back(csv_names ? horizon_key(o) : horizon_label(o));  // CSV column "1s", else "1 s"
  }
  if (avg) t.header.push_back(csv_names ? "avg" : "Avg.");
  auto add_row = [&](const std::string& name, auto metric, double avg_value) {
    std::vector<std::string> r{name};
    for (auto o : ev.offsets()) r.push_back(fmt(metric(ev.at(o)), 100));
    if (avg) r.push_back(fmt(avg_value, 100));
    t.rows.push_back(std::move(r));
  };
  auto add_rows = [&](const std::string& name, const std::string& key, auto metric, auto average) {
    add_row(name, metric, average(ev));
    for (const auto& b : baselines) {
      const ForecastOccEvaluator& be = b.scores;
      std::vector<std::string> r{csv_names ? b.key + "/" + key : name + ", " + b.label};
      for (auto o : ev.offsets()) r.push_back(fmt(metric(be.at(o)), 100));
      if (avg) r.push_back(fmt(average(be), 100));
      t.rows.push_back(std::move(r));
    }
  };
  add_rows("mIoU", "miou", [](const OccConfusion& c) { return c.miou(); },
           [](const ForecastOccEvaluator& e) { return e.average_miou(); });
  add_rows("IoU", "iou", [](const OccConfusion& c) { return c.geometric_iou(); },
           [](const ForecastOccEvaluator& e) { return e.average_iou(); });
  const auto& names = occ::kLabelNames;
  const int64_t nsem = ev.at(ev.offsets()[0]).num_classes() - 1;
  for (int64_t c = 0; c < nsem; ++c) {
    double s = 0;
    int n = 0;
    for (auto o : ev.offsets())
      if (o > 0) {
        s += ev.at(o).per_class_iou()[static_cast<size_t>(c)];
        ++n;
      }
    const std::string name = c < occ::kNumLabels ? names[static_cast<size_t>(c)] : "class_" + std::to_string(c);
    add_row(csv_names ? "iou_" + name : name,
            [c](const OccConfusion& a) { return a.per_class_iou()[static_cast<size_t>(c)]; },
            n ? s / n : std::nan(""));
  }
  return t;
}

std::string occ_samples(const ForecastOccEvaluator& ev) {
  std::ostringstream os;
  for (size_t i = 0; i < ev.offsets().size(); ++i)
    os << (i ? ", " : "") << horizon_label(ev.offsets()[i]) << ": " << ev.at(ev.offsets()[i]).num_samples();
  return os.str();
}

Table plan_table(const PlanningResult& r, bool csv_names) {
  Table t;
  t.header.push_back("metric");
  for (const auto& h : r.horizons) t.header.push_back(csv_names ? std::to_string(h.seconds) + "s"
                                                                : std::to_string(h.seconds) + " s");
  t.header.push_back(csv_names ? "avg" : "Avg.");
  auto add_row = [&](const std::string& name, auto get, double avg, double scale) {
    std::vector<std::string> row{name};
    for (const auto& h : r.horizons) row.push_back(fmt(get(h), scale));
    row.push_back(fmt(avg, scale));
    t.rows.push_back(std::move(row));
  };
  add_row(csv_names ? "l2_stp3_m" : "L2 (m), ST-P3: avg up to T", [](const auto& h) { return h.l2_stp3; },
          r.avg_l2_stp3(), 1);
  add_row(csv_names ? "col_stp3_pct" : "Col. (%), ST-P3: avg up to T", [](const auto& h) { return h.col_stp3; },
          r.avg_col_stp3(), 100);
  add_row(csv_names ? "l2_uniad_m" : "L2 (m), UniAD: at T", [](const auto& h) { return h.l2_uniad; },
          r.avg_l2_uniad(), 1);
  add_row(csv_names ? "col_uniad_pct" : "Col. (%), UniAD: at T", [](const auto& h) { return h.col_uniad; },
          r.avg_col_uniad(), 100);
  add_row(csv_names ? "obj_col_stp3_pct" : "point Col. (%), ST-P3", [](const auto& h) { return h.obj_col_stp3; },
          r.avg_obj_col_stp3(), 100);
  add_row(csv_names ? "obj_col_uniad_pct" : "point Col. (%), UniAD", [](const auto& h) { return h.obj_col_uniad; },
          r.avg_obj_col_uniad(), 100);
  return t;
}

std::string plan_protocol(const PlanningResult& r, const ReportInfo& info) {
  if (!info.protocol.empty()) return info.protocol;
  return std::string("ST-P3 planning metric (AD-MLP deps/stp3 PlanningMetric") +
         (r.admlp_variant ? ", AD-MLP PlanningMetric_3 variant: near-zero predictions zeroed, lateral mirror" : "") +
         "), GT-box obstacle maps, ego box 4.084 x 1.85 m";
}

}  // namespace

std::string pct2(double fraction) { return fmt(fraction, 100); }
std::string fixed2(double value) { return fmt(value, 1); }

std::string occ_protocol(VisibilityMask mask) {
  const std::string m = mask == VisibilityMask::kCamera  ? "camera visibility mask"
                        : mask == VisibilityMask::kLidar ? "lidar visibility mask"
                                                         : "no visibility mask";
  return "Occ3D-nuScenes, " + m + ", 17-class mIoU (free excluded, NaN classes dropped), dataset-level confusion";
}

std::vector<OccBaseline> occ_standard_baselines(const ForecastOccEvaluator& model, const ForecastOccEvaluator& copy) {
  SW_CHECK(copy.offsets() == model.offsets(), "copy baseline: other horizons than the model");
  OccBaseline c{"copy current frame", "baseline_copy",
                "copy current frame: the 0 s prediction scored against the ground truth of every horizon", copy};
  return {c, occ_most_frequent_baseline(model)};
}

OccBaseline occ_most_frequent_baseline(const ForecastOccEvaluator& model) {
  OccBaseline m{"most frequent class", "baseline_most_frequent",
                "most frequent class: every voxel labelled with the horizon's most frequent ground-truth class",
                ForecastOccEvaluator(model.offsets(), model.at(model.offsets()[0]).num_classes())};
  for (auto o : model.offsets()) {
    const OccConfusion& c = model.at(o);
    m.scores.at(o) = c.constant_prediction(c.most_frequent_gt_class());
  }
  return m;
}

std::string occ_table_markdown(const ForecastOccEvaluator& ev, const ReportInfo& info,
                               const std::vector<OccBaseline>& baselines) {
  auto meta = common_meta(info, occ_samples(ev));
  std::vector<std::string> notes;
  for (const auto& b : baselines)
    if (!b.description.empty()) notes.push_back("- " + b.description + ".");
  return markdown(occ_table(ev, false, baselines), meta, "Occupancy", notes);
}

std::string occ_table_csv(const ForecastOccEvaluator& ev, const ReportInfo& info,
                          const std::vector<OccBaseline>& baselines) {
  return csv(occ_table(ev, true, baselines), common_meta(info, occ_samples(ev)));
}

std::string plan_table_markdown(const PlanningResult& r, const ReportInfo& info) {
  ReportInfo i = info;
  i.protocol = plan_protocol(r, info);
  return markdown(plan_table(r, false), common_meta(i, std::to_string(r.num_samples)), "Planning");
}

std::string plan_table_csv(const PlanningResult& r, const ReportInfo& info) {
  ReportInfo i = info;
  i.protocol = plan_protocol(r, info);
  return csv(plan_table(r, true), common_meta(i, std::to_string(r.num_samples)));
}

}  // namespace sw
