#include "evaluator/explain_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/files.h"
#include "evaluator/metrics.h"

namespace avdrl::evaluator {
namespace {


constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kLeaderColours[3] = {"#1f77b4", "#d62728", "#2ca02c"};  // same, left, right
constexpr int kMaxDashTypes = 4;  // heads beyond this reuse dash types
// Figure sizes (px).
constexpr FigureSize kGridFigure{1100, 860};
constexpr FigureSize kWideFigure{1100, 520};

std::string Num(double v) { return absl::StrFormat("%.10g", v); }

std::string HeadColumnName(int h, int slot) {
  return absl::StrCat("h", h + 1, "_", sim::kSlotNames[slot]);
}

std::string FormatR(double r) { return std::isnan(r) ? std::string("n/a") : absl::StrFormat("%.3f", r); }

// Common gnuplot preamble of every figure: CSV with a header line.
std::string Preamble() {
  return "reset\nset datafile separator ','\nset datafile columnheaders\nset grid lc rgb '#dddddd'\n";
}

// A panel with no data: axes and a note, without reading any file.
std::string EmptyPanel(const std::string& title, const std::string& note) {
  return absl::StrCat("set title ", GnuplotQuote(title), "\nset label 1 ", GnuplotQuote(note),
                      " at graph 0.5, graph 0.5 center\nplot -1 notitle\nunset label 1\n");
}

absl::Status Write(const std::string& dir, const std::string& name, const std::string& text) {
  return WriteFileAtomic((std::filesystem::path(dir) / name).string(), text);
}

}  // namespace

std::string LaneChangesCsv(const std::vector<LaneChangeEvent>& events) {
  std::string out =
      "event,episode,seed,step,time_s,from_lane,to_lane,type,left,censored,spatial_points\n";
  for (const LaneChangeEvent& e : events) {
    absl::StrAppend(&out, e.id, ",", e.episode, ",", e.seed, ",", e.change.step, ",", Num(e.time_s),
                    ",", e.change.from_lane, ",", e.change.to_lane, ",",
                    static_cast<int>(e.change.type), ",", e.change.left() ? 1 : 0, ",",
                    e.change.censored ? 1 : 0, ",", e.spatial_points, "\n");
  }
  return out;
}

// ---- Output -------------------------------------------------------------------------------------

namespace {

// Renders and adds a figure; a gnuplot failure only marks the figure as not rendered.
void RenderAndAdd(FigureRenderer* renderer, const std::string& dir, const std::string& script,
                  FigureSize size, Figure fig, HtmlReport* report, const std::string& prefix) {
  (void)renderer->Render(dir, script, size, &fig);
  report->AddFigure(fig, prefix);
}

absl::Status WriteSpatial(const Explainer& ex, const std::string& dir, FigureRenderer* renderer,
                          HtmlReport* report, const std::string& prefix) {
  const int H = ex.heads();
  std::string corr_csv = "type,type_name,head,n,pearson_r\n";
  HtmlTable table;
  table.caption = "Pearson r of the target-lane leader's attention weight and its normalised distance";
  table.header = {"lane change", "lane changes", "points"};
  for (int h = 0; h < H; ++h) table.header.push_back(absl::StrCat("r, head ", h + 1));
  std::vector<std::string> data_files;
  for (LaneChangeType type : kAllLaneChangeTypes) {
    const std::string tn = LaneChangeTypeName(type);
    const auto& points = ex.spatial_points(type);
    std::string pts = "event,episode,step,rel_time_s,distance_norm,distance_m";
    for (int h = 0; h < H; ++h) absl::StrAppend(&pts, ",h", h + 1, "_weight");
    pts += "\n";
    for (const SpatialPoint& p : points) {
      absl::StrAppend(&pts, p.event, ",", p.episode, ",", p.step, ",", Num(p.rel_time_s), ",",
                      Num(p.distance_norm), ",", Num(p.distance_m));
      for (double w : p.weight) absl::StrAppend(&pts, ",", Num(w));
      pts += "\n";
    }
    const std::string pts_name = absl::StrCat("spatial_points_", tn, ".csv");
    if (absl::Status st = Write(dir, pts_name, pts); !st.ok()) return st;
    data_files.push_back(pts_name);
    std::vector<std::string> row = {LaneChangeTypeTitle(type), absl::StrCat(ex.EventCount(type)),
                                    absl::StrCat(points.size())};
    for (int h = 0; h < H; ++h) {
      const double r = ex.SpatialCorrelation(type, h);
      absl::StrAppend(&corr_csv, static_cast<int>(type), ",", tn, ",", h + 1, ",", points.size(),
                      ",", Num(r), "\n");
      row.push_back(FormatR(r));
      const Histogram2D hist = ex.SpatialHistogram(type, h);
      std::string csv =
          "distance_lo,distance_hi,distance_center,weight_lo,weight_hi,weight_center,count\n";
      for (int i = 0; i < hist.nx(); ++i) {
        for (int j = 0; j < hist.ny(); ++j) {
          absl::StrAppend(&csv, Num(hist.EdgeX(i)), ",", Num(hist.EdgeX(i + 1)), ",",
                          Num(0.5 * (hist.EdgeX(i) + hist.EdgeX(i + 1))), ",", Num(hist.EdgeY(j)),
                          ",", Num(hist.EdgeY(j + 1)), ",",
                          Num(0.5 * (hist.EdgeY(j) + hist.EdgeY(j + 1))), ",", hist.count(i, j),
                          "\n");
        }
        csv += "\n";  // gnuplot: one scan line per distance bin
      }
      if (absl::Status st = Write(dir, absl::StrCat("spatial_hist_", tn, "_h", h + 1, ".csv"), csv);
          !st.ok()) {
        return st;
      }
    }
    table.rows.push_back(std::move(row));
  }
  if (absl::Status st = Write(dir, "spatial_correlation.csv", corr_csv); !st.ok()) return st;
  data_files.push_back("spatial_correlation.csv");

  report->Subsection("Spatial: attention of the target-lane leader against its distance (Fig. 7)");
  report->Paragraph(absl::StrFormat(
      "Each panel is a 2D histogram of the attention weight that a head gives the leader of the "
      "target lane (the left leader before a left change, the right leader before a right change) "
      "against that leader's distance divided by the perception distance (%g m), over the %g s "
      "before each lane-change point while the ego is still in the source lane.",
      ex.header().distance_scale_m(), ex.options().spatial_window_s));
  report->Table(table);
  for (int h = 0; h < H; ++h) {
    std::string gp = Preamble();
    absl::StrAppend(&gp,
                    "set palette defined (0 '#ffffff', 1 '#c6dbef', 3 '#4292c6', 6 '#08306b')\n"
                    "set xrange [0:1]\nset yrange [0:1]\nset cbrange [0:*]\n"
                    "set xlabel 'normalised distance to the target-lane leader'\n"
                    "set ylabel 'attention weight'\nset cblabel 'steps'\n",
                    "set multiplot layout 2,2 title ",
                    GnuplotQuote(absl::StrCat("Head ", h + 1,
                                              ": target-lane leader attention vs distance, ",
                                              ex.options().spatial_window_s,
                                              " s before each lane change")),
                    "\n");
    std::vector<std::string> files;
    for (LaneChangeType type : kAllLaneChangeTypes) {
      const std::string tn = LaneChangeTypeName(type);
      const size_t n = ex.spatial_points(type).size();
      const std::string title =
          absl::StrCat(LaneChangeTypeTitle(type), " (", ex.EventCount(type), " changes, ", n,
                       " points, r = ", FormatR(ex.SpatialCorrelation(type, h)), ")");
      if (n == 0) {
        absl::StrAppend(&gp, EmptyPanel(title, "no data"));
        continue;
      }
      const std::string file = absl::StrCat("spatial_hist_", tn, "_h", h + 1, ".csv");
      files.push_back(file);
      absl::StrAppend(&gp, "set title ", GnuplotQuote(title), "\nplot ", GnuplotQuote(file),
                      " using 3:6:7 with image notitle\n");
    }
    gp += "unset multiplot\n";
    Figure fig;
    fig.name = absl::StrCat("spatial_h", h + 1);
    fig.title = absl::StrCat("Spatial explainability, head ", h + 1);
    fig.caption =
        "Counts of steps per (distance, weight) bin, one panel per lane-change subtype; r is "
        "Pearson's correlation of weight and distance over the points.";
    fig.data_files = files;
    for (const std::string& d : data_files) fig.data_files.push_back(d);
    RenderAndAdd(renderer, dir, gp, kGridFigure, fig, report, prefix);
  }
  return absl::OkStatus();
}

std::string DashType(int h) { return absl::StrCat(h % kMaxDashTypes + 1); }

absl::Status WriteTemporal(const Explainer& ex, const std::string& dir, FigureRenderer* renderer,
                           HtmlReport* report, const std::string& prefix) {
  const int H = ex.heads();
  const double dt = ex.policy_dt_s();
  report->Subsection("Temporal: attention of the three lanes' leaders around a lane change (Fig. 8)");
  report->Paragraph(absl::StrFormat(
      "Weights of the leader, left leader and right leader (relative to the ego's lane at each "
      "step) from %g s before to %g s after the lane-change point (the dashed vertical line: the "
      "first step in the new lane). Colour: slot; line style: head.",
      ex.options().temporal_before_s, ex.options().temporal_after_s));
  for (const std::string& m : [&] {
         std::vector<std::string> v;
         for (const auto& c : ex.MissingChosen()) {
           v.push_back(absl::StrCat("episode ", c.first, " has no lane change at step ", c.second));
         }
         return v;
       }()) {
    report->Html(absl::StrCat("<div class=\"missing\">", HtmlEscape(m), "</div>"));
  }
  // Chosen examples.
  for (const TemporalExample& e : ex.examples()) {
    const std::string tn = LaneChangeTypeName(e.event.change.type);
    const std::string base = absl::StrCat("temporal_ep", e.event.episode, "_step", e.event.change.step);
    std::string csv = "offset,rel_time_s,step,lane,leader_present,left_leader_present,right_leader_present";
    for (int h = 0; h < H; ++h) {
      for (int k = 0; k < 3; ++k) absl::StrAppend(&csv, ",", HeadColumnName(h, kLeaderSlots[k]));
    }
    csv += "\n";
    for (const TemporalSample& s : e.samples) {
      if (!s.valid) continue;
      absl::StrAppend(&csv, s.offset, ",", Num(s.offset * dt), ",", s.step, ",", s.lane, ",",
                      s.present[0] ? 1 : 0, ",", s.present[1] ? 1 : 0, ",", s.present[2] ? 1 : 0);
      for (int h = 0; h < H; ++h) {
        for (int k = 0; k < 3; ++k) absl::StrAppend(&csv, ",", Num(s.weight[h][k]));
      }
      csv += "\n";
    }
    const std::string file = base + ".csv";
    if (absl::Status st = Write(dir, file, csv); !st.ok()) return st;
    std::string gp = Preamble();
    absl::StrAppend(&gp, "set xlabel 'time relative to the lane-change point (s)'\n",
                    absl::StrFormat("set xrange [%g:%g]\n", -ex.options().temporal_before_s,
                                    ex.options().temporal_after_s),
                    "set ylabel 'attention weight'\nset yrange [0:1.05]\nset key outside right top\n",
                    "set arrow 1 from 0, graph 0 to 0, graph 1 nohead dt 2 lw 2 lc rgb '#555555'\n",
                    "set title ",
                    GnuplotQuote(absl::StrCat(LaneChangeTypeTitle(e.event.change.type), ": episode ",
                                              e.event.episode, " (seed ", e.event.seed, "), t = ",
                                              e.event.time_s, " s")),
                    "\nplot ");
    for (int h = 0; h < H; ++h) {
      for (int k = 0; k < 3; ++k) {
        const int col = 8 + h * 3 + k;
        absl::StrAppend(&gp, h + k > 0 ? ", \\\n     " : "", GnuplotQuote(file), " using 2:", col,
                        " with linespoints pt 7 ps 0.5 lw 2 dt ", DashType(h), " lc rgb '",
                        kLeaderColours[k], "' title ",
                        GnuplotQuote(absl::StrCat("head ", h + 1, " ", sim::kSlotNames[kLeaderSlots[k]])));
      }
    }
    gp += "\n";
    Figure fig;
    fig.name = base;
    fig.title = absl::StrCat("Temporal explainability, ", LaneChangeTypeTitle(e.event.change.type),
                             " (episode ", e.event.episode, ", step ", e.event.change.step, ")");
    fig.caption = absl::StrCat("Lane change #", e.event.id, " from lane ", e.event.change.from_lane,
                               " to lane ", e.event.change.to_lane,
                               e.event.change.censored ? " (censored: near the episode end)" : "", ".");
    fig.data_files = {file};
    RenderAndAdd(renderer, dir, gp, kWideFigure, fig, report, prefix);
  }
  // Means per subtype.
  for (LaneChangeType type : kAllLaneChangeTypes) {
    if (ex.EventCount(type) == 0) continue;
    const std::string tn = LaneChangeTypeName(type);
    const std::vector<TemporalMeanPoint> pts = ex.TemporalMean(type);
    std::string csv = "offset,rel_time_s,n";
    for (int h = 0; h < H; ++h) {
      for (int k = 0; k < 3; ++k) {
        const std::string c = HeadColumnName(h, kLeaderSlots[k]);
        absl::StrAppend(&csv, ",", c, "_mean,", c, "_sd");
      }
    }
    csv += "\n";
    for (const TemporalMeanPoint& p : pts) {
      if (p.n == 0) continue;
      absl::StrAppend(&csv, p.offset, ",", Num(p.offset * dt), ",", p.n);
      for (int h = 0; h < H; ++h) {
        for (int k = 0; k < 3; ++k) absl::StrAppend(&csv, ",", Num(p.mean[h][k]), ",", Num(p.sd[h][k]));
      }
      csv += "\n";
    }
    const std::string file = absl::StrCat("temporal_mean_", tn, ".csv");
    if (absl::Status st = Write(dir, file, csv); !st.ok()) return st;
    std::string gp = Preamble();
    absl::StrAppend(&gp, "set xlabel 'time relative to the lane-change point (s)'\n",
                    absl::StrFormat("set xrange [%g:%g]\n", -ex.options().temporal_before_s,
                                    ex.options().temporal_after_s),
                    "set ylabel 'attention weight'\nset yrange [0:1.05]\nset key top left\n",
                    "set style fill transparent solid 0.18 noborder\n",
                    "set arrow 1 from 0, graph 0 to 0, graph 1 nohead dt 2 lw 2 lc rgb '#555555'\n",
                    "set multiplot layout 1,", H, " title ",
                    GnuplotQuote(absl::StrCat(LaneChangeTypeTitle(type), ": mean +- sd over ",
                                              ex.EventCount(type), " lane changes")),
                    "\n");
    for (int h = 0; h < H; ++h) {
      absl::StrAppend(&gp, "set title ", GnuplotQuote(absl::StrCat("head ", h + 1)), "\nplot ");
      for (int k = 0; k < 3; ++k) {
        const int mean_col = 4 + (h * 3 + k) * 2, sd_col = mean_col + 1;
        absl::StrAppend(&gp, k > 0 ? ", \\\n     " : "", GnuplotQuote(file), " using 2:($", mean_col,
                        "-$", sd_col, "):($", mean_col, "+$", sd_col,
                        ") with filledcurves lc rgb '", kLeaderColours[k], "' notitle, \\\n     ",
                        GnuplotQuote(file), " using 2:", mean_col, " with lines lw 2 lc rgb '",
                        kLeaderColours[k], "' title ", GnuplotQuote(sim::kSlotNames[kLeaderSlots[k]]));
      }
      gp += "\n";
    }
    gp += "unset multiplot\n";
    Figure fig;
    fig.name = absl::StrCat("temporal_mean_", tn);
    fig.title = absl::StrCat("Mean attention around the lane change, ", LaneChangeTypeTitle(type));
    fig.caption = "Lines: mean weight over the lane changes of the subtype; bands: +- one standard "
                  "deviation. Column n of the CSV counts the lane changes whose episode covers each offset.";
    fig.data_files = {file};
    RenderAndAdd(renderer, dir, gp, kWideFigure, fig, report, prefix);
  }
  return absl::OkStatus();
}

absl::Status WriteHeads(const Explainer& ex, const std::string& dir, FigureRenderer* renderer,
                        HtmlReport* report, const std::string& prefix) {
  const int H = ex.heads();
  std::string csv = "head,slot,slot_name,share,presence_rate,mean_when_present,corr_distance,n_present\n";
  std::string share = "slot,slot_name", corr = "slot,slot_name";
  for (int h = 0; h < H; ++h) {
    absl::StrAppend(&share, ",head_", h + 1);
    absl::StrAppend(&corr, ",head_", h + 1);
  }
  share += "\n";
  corr += "\n";
  HtmlTable table;
  table.caption = "Per head: share of attention per slot (mean weight over all steps) and Pearson r "
                  "of the slot's weight with its distance (steps where the slot is present)";
  table.header = {"slot", "present"};
  for (int h = 0; h < H; ++h) {
    table.header.push_back(absl::StrCat("share h", h + 1));
    table.header.push_back(absl::StrCat("r(dist) h", h + 1));
  }
  for (int j = 0; j < sim::kObsRows; ++j) {
    absl::StrAppend(&share, j, ",", sim::kSlotNames[j]);
    if (j > 0) absl::StrAppend(&corr, j, ",", sim::kSlotNames[j]);
    std::vector<std::string> row = {sim::kSlotNames[j]};
    for (int h = 0; h < H; ++h) {
      const HeadSlotSummary s = ex.HeadSummary(h, j);
      if (h == 0) row.push_back(absl::StrFormat("%.1f%%", 100 * s.presence_rate));
      absl::StrAppend(&csv, h + 1, ",", j, ",", sim::kSlotNames[j], ",", Num(s.share), ",",
                      Num(s.presence_rate), ",", Num(s.mean_when_present), ",", Num(s.corr_distance),
                      ",", s.n_present, "\n");
      absl::StrAppend(&share, ",", Num(s.share));
      if (j > 0) absl::StrAppend(&corr, ",", std::isnan(s.corr_distance) ? "0" : Num(s.corr_distance));
      row.push_back(absl::StrFormat("%.3f", s.share));
      row.push_back(j == 0 ? "" : FormatR(s.corr_distance));
    }
    share += "\n";
    if (j > 0) corr += "\n";
    table.rows.push_back(std::move(row));
  }
  for (const auto& [name, text] : {std::pair<const char*, const std::string*>{"head_summary.csv", &csv},
                                   {"head_share.csv", &share}, {"head_distance_corr.csv", &corr}}) {
    if (absl::Status st = Write(dir, name, *text); !st.ok()) return st;
  }
  report->Subsection("Attention heads");
  // One sentence per head, so that "head 1 tracks X, head 2 the leader" can be checked.
  for (int h = 0; h < H; ++h) {
    int top = 0, strongest = 1;
    for (int j = 0; j < sim::kObsRows; ++j) {
      if (ex.HeadSummary(h, j).share > ex.HeadSummary(h, top).share) top = j;
      const double r = ex.HeadSummary(h, j).corr_distance, rs = ex.HeadSummary(h, strongest).corr_distance;
      if (j > 0 && !std::isnan(r) && (std::isnan(rs) || std::fabs(r) > std::fabs(rs))) strongest = j;
    }
    report->Paragraph(absl::StrFormat(
        "Head %d gives the most attention to the %s (%.1f%% of its weight); its weight depends most "
        "on distance for the %s (r = %s).",
        h + 1, sim::kSlotNames[top], 100 * ex.HeadSummary(h, top).share, sim::kSlotNames[strongest],
        FormatR(ex.HeadSummary(h, strongest).corr_distance)));
  }
  report->Table(table);
  std::string gp = Preamble();
  absl::StrAppend(&gp,
                  "set style data histograms\nset style histogram clustered gap 1\n"
                  "set style fill solid 0.85 border -1\nset boxwidth 0.9\nset xtics rotate by -25 scale 0\n"
                  "set key top right\nset multiplot layout 1,2\n"
                  "set title 'Share of attention per slot'\nset yrange [0:1]\nset ylabel 'mean weight'\n"
                  "plot for [h=1:", H, "] 'head_share.csv' using (column(h+2)):xtic(2) title sprintf('head %d', h)\n"
                  "set title 'Correlation of weight with distance (slot present)'\nset yrange [-1:1]\n"
                  "set ylabel 'Pearson r'\n"
                  "plot for [h=1:", H, "] 'head_distance_corr.csv' using (column(h+2)):xtic(2) title sprintf('head %d', h)\n"
                  "unset multiplot\n");
  Figure fig;
  fig.name = "head_summary";
  fig.title = "What each head attends to";
  fig.caption = "Left: the mean weight of each slot over all steps (sums to 1 per head). Right: "
                "Pearson r of a slot's weight with its distance to the ego (0 drawn where undefined).";
  fig.data_files = {"head_summary.csv", "head_share.csv", "head_distance_corr.csv"};
  RenderAndAdd(renderer, dir, gp, kWideFigure, fig, report, prefix);
  return absl::OkStatus();
}

}  // namespace

absl::Status WriteExplainability(const Explainer& ex, const std::string& dir,
                                 FigureRenderer* renderer, HtmlReport* report,
                                 const std::string& prefix) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", dir, "': ", ec.message()));
  if (absl::Status st = Write(dir, "lane_changes.csv", LaneChangesCsv(ex.events())); !st.ok()) return st;

  report->Section("Explainability");
  HtmlTable counts;
  counts.caption = absl::StrFormat(
      "Lane changes over %d episodes (%lld steps); a change reversed within %g s counts as none",
      ex.episodes(), static_cast<long long>(ex.steps()), ex.options().reversal_window_s);
  counts.header = {"subtype", "count", "censored (near the end)"};
  for (LaneChangeType type : kAllLaneChangeTypes) {
    int censored = 0;
    for (const LaneChangeEvent& e : ex.events()) censored += e.change.type == type && e.change.censored;
    counts.rows.push_back({LaneChangeTypeTitle(type), absl::StrCat(ex.EventCount(type)),
                           absl::StrCat(censored)});
  }
  report->Table(counts);
  report->Links({{"lane_changes.csv (every lane change)", prefix + "lane_changes.csv"}});
  if (ex.heads() == 0) {
    report->Paragraph("This model has no attention weights (MLP baseline): only its lane changes are "
                      "reported.");
    return absl::OkStatus();
  }
  if (absl::Status st = WriteHeads(ex, dir, renderer, report, prefix); !st.ok()) return st;
  if (absl::Status st = WriteSpatial(ex, dir, renderer, report, prefix); !st.ok()) return st;
  return WriteTemporal(ex, dir, renderer, report, prefix);
}

}  // namespace avdrl::evaluator
