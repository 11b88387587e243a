#include "evaluator/metrics.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/csv.h"

namespace avdrl::evaluator {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

constexpr const char* kEpisodeColumns[] = {
    "episode",  "seed",    "length",         "ttc_below_1s_ratio", "min_ttc_s",   "mean_speed_mps",
    "distance_m", "crashed", "offroad", "episode_return", "lane_changes"};

}  // namespace

std::vector<int> LaneSequence(const proto::EpisodeTrace& episode) {
  std::vector<int> lanes;
  if (episode.steps_size() == 0) return lanes;
  lanes.reserve(episode.steps_size() + 1);
  for (const proto::TraceStep& s : episode.steps()) lanes.push_back(s.ego().lane());
  lanes.push_back(episode.final_ego().lane());
  return lanes;
}

int ReversalWindowSteps(double reversal_window_s, double policy_dt_s) {
  return std::max(0, static_cast<int>(std::lround(reversal_window_s / policy_dt_s)));
}

EpisodeMetrics ComputeEpisodeMetrics(const proto::EpisodeTrace& ep, int lanes_count,
                                     int reversal_window_steps) {
  EpisodeMetrics m;
  m.episode = ep.episode();
  m.seed = ep.seed();
  const int T = ep.steps_size();
  m.length = T;
  m.min_ttc_s = kInf;
  if (T == 0) return m;
  int below = 0;
  double speed_sum = 0;
  for (int t = 0; t < T; ++t) {
    const proto::TraceStep& s = ep.steps(t);
    if (s.ttc_s() < kTtcThresholdS) ++below;
    m.min_ttc_s = std::min(m.min_ttc_s, s.ttc_s());
    m.episode_return += s.reward();
    // The state after step t: the next step's "before", or the final state.
    const proto::EgoState& after = t + 1 < T ? ep.steps(t + 1).ego() : ep.final_ego();
    speed_sum += after.vx_mps();
    m.crashed = m.crashed || after.crashed();
    m.offroad = m.offroad || !after.on_road();
  }
  m.ttc_below_1s_ratio = static_cast<double>(below) / T;
  m.mean_speed_mps = speed_sum / T;
  m.distance_m = ep.final_ego().x_m() - ep.steps(0).ego().x_m();
  m.lane_changes = static_cast<int>(
      DetectLaneChanges(LaneSequence(ep), lanes_count, reversal_window_steps).size());
  return m;
}

const char* MetricName(Metric m) {
  switch (m) {
    case Metric::kTtcBelow1s: return "ttc_below_1s_ratio";
    case Metric::kMinTtc: return "min_ttc_s";
    case Metric::kMeanSpeed: return "mean_speed_mps";
    case Metric::kDistance: return "distance_m";
    case Metric::kReturn: return "episode_return";
    case Metric::kLength: return "length";
    case Metric::kLaneChanges: return "lane_changes";
    case Metric::kCrashRate: return "crash_rate";
    case Metric::kOffroadRate: return "offroad_rate";
  }
  return "unknown";
}

const char* MetricTitle(Metric m) {
  switch (m) {
    case Metric::kTtcBelow1s: return "TTC < 1 s ratio";
    case Metric::kMinTtc: return "minimum TTC (s)";
    case Metric::kMeanSpeed: return "average speed (m/s)";
    case Metric::kDistance: return "distance travelled (m)";
    case Metric::kReturn: return "episode return";
    case Metric::kLength: return "episode length (steps)";
    case Metric::kLaneChanges: return "lane changes per episode";
    case Metric::kCrashRate: return "crash rate";
    case Metric::kOffroadRate: return "off-road rate";
  }
  return "unknown";
}

bool IsRate(Metric m) { return m == Metric::kCrashRate || m == Metric::kOffroadRate; }

bool IsRatio(Metric m) { return m == Metric::kTtcBelow1s; }

const char* IntervalName(Metric m) {
  if (IsRate(m)) return "wilson";
  if (IsRatio(m)) return "logit_t";
  return "t";
}

double MetricValue(const EpisodeMetrics& e, Metric m, double ttc_cap_s) {
  switch (m) {
    case Metric::kTtcBelow1s: return e.ttc_below_1s_ratio;
    case Metric::kMinTtc: return std::min(e.min_ttc_s, ttc_cap_s);
    case Metric::kMeanSpeed: return e.mean_speed_mps;
    case Metric::kDistance: return e.distance_m;
    case Metric::kReturn: return e.episode_return;
    case Metric::kLength: return e.length;
    case Metric::kLaneChanges: return e.lane_changes;
    case Metric::kCrashRate: return e.crashed ? 1 : 0;
    case Metric::kOffroadRate: return e.offroad ? 1 : 0;
  }
  return 0;
}

Summary Summarise(const std::vector<EpisodeMetrics>& episodes, double ttc_cap_s) {
  Summary s;
  s.episodes = static_cast<int>(episodes.size());
  s.ttc_cap_s = ttc_cap_s;
  for (int k = 0; k < kNumMetrics; ++k) {
    const Metric m = static_cast<Metric>(k);
    if (IsRate(m)) {
      int successes = 0;
      for (const EpisodeMetrics& e : episodes) successes += MetricValue(e, m, ttc_cap_s) > 0;
      s.metric[k] = WilsonInterval(successes, s.episodes);
      continue;
    }
    std::vector<double> x;
    x.reserve(episodes.size());
    for (const EpisodeMetrics& e : episodes) x.push_back(MetricValue(e, m, ttc_cap_s));
    // Ratios in [0, 1]: a t interval on the logit scale (delta method), which stays inside [0, 1]
    // where the plain t interval of a few high ratios among many zeros goes below 0.
    s.metric[k] = IsRatio(m) ? RatioMeanConfidenceInterval(x) : MeanConfidenceInterval(x);
  }
  return s;
}

std::string EpisodesCsv(const std::vector<EpisodeMetrics>& episodes) {
  std::string out;
  for (const char* c : kEpisodeColumns) absl::StrAppend(&out, out.empty() ? "" : ",", c);
  out += "\n";
  for (const EpisodeMetrics& e : episodes) {
    absl::StrAppend(&out, e.episode, ",", e.seed, ",", e.length, ",", FormatDouble17(e.ttc_below_1s_ratio),
                    ",", FormatDouble17(e.min_ttc_s), ",", FormatDouble17(e.mean_speed_mps), ",",
                    FormatDouble17(e.distance_m), ",", e.crashed ? 1 : 0, ",", e.offroad ? 1 : 0,
                    ",", FormatDouble17(e.episode_return), ",", e.lane_changes, "\n");
  }
  return out;
}

absl::StatusOr<std::vector<EpisodeMetrics>> ReadEpisodesCsv(const std::string& path) {
  absl::StatusOr<CsvTable> table = ReadNumericCsv(path, /*has_header=*/true);
  if (!table.ok()) return table.status();
  int col[std::size(kEpisodeColumns)];
  for (size_t i = 0; i < std::size(kEpisodeColumns); ++i) {
    col[i] = table->Column(kEpisodeColumns[i]);
    if (col[i] < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("'", path, "' has no column '", kEpisodeColumns[i], "'"));
    }
  }
  std::vector<EpisodeMetrics> out;
  out.reserve(table->rows.size());
  for (const std::vector<double>& r : table->rows) {
    EpisodeMetrics e;
    e.episode = static_cast<int>(r[col[0]]);
    e.seed = static_cast<uint64_t>(r[col[1]]);
    e.length = static_cast<int>(r[col[2]]);
    e.ttc_below_1s_ratio = r[col[3]];
    e.min_ttc_s = r[col[4]];
    e.mean_speed_mps = r[col[5]];
    e.distance_m = r[col[6]];
    e.crashed = r[col[7]] != 0;
    e.offroad = r[col[8]] != 0;
    e.episode_return = r[col[9]];
    e.lane_changes = static_cast<int>(r[col[10]]);
    out.push_back(e);
  }
  return out;
}

std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20) {
          absl::StrAppendFormat(&out, "\\u%04x", c);
        } else {
          out.push_back(static_cast<char>(c));
        }
    }
  }
  return out + "\"";
}

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  // The shortest text that reads back as the same double (0.95, not 0.94999999999999996).
  const std::to_chars_result r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string SummaryJson(const Summary& s, const proto::RunInfo& info) {
  const proto::CheckpointInfo& c = info.checkpoint();
  std::string out = "{\n";
  absl::StrAppend(&out, "  \"label\": ", JsonString(info.label()), ",\n");
  absl::StrAppend(&out, "  \"checkpoint\": {\"source\": ", JsonString(c.source()),
                  ", \"path\": ", JsonString(c.path()), ", \"policy_version\": ", c.policy_version(),
                  ", \"env_steps\": ", c.env_steps(), ", \"architecture\": ",
                  JsonString(c.architecture()), ", \"attention_heads\": ", c.attention_heads(),
                  ", \"parameter_count\": ", c.parameter_count(), "},\n");
  absl::StrAppend(&out, "  \"seed\": ", info.seed(), ",\n  \"episodes\": ", s.episodes,
                  ",\n  \"stochastic\": ", info.stochastic() ? "true" : "false",
                  ",\n  \"ttc_threshold_s\": ", JsonNumber(kTtcThresholdS),
                  ",\n  \"ttc_cap_s\": ", JsonNumber(s.ttc_cap_s),
                  ",\n  \"confidence_level\": ", JsonNumber(kConfidenceLevel),
                  ",\n  \"metrics\": {\n");
  for (int k = 0; k < kNumMetrics; ++k) {
    const Metric m = static_cast<Metric>(k);
    const MeanCi& v = s.metric[k];
    absl::StrAppend(&out, "    ", JsonString(MetricName(m)), ": {\"mean\": ", JsonNumber(v.mean),
                    ", \"sd\": ", JsonNumber(v.sd), ", \"ci_low\": ", JsonNumber(v.lo),
                    ", \"ci_high\": ", JsonNumber(v.hi), ", \"n\": ", v.n, ", \"interval\": ",
                    JsonString(IntervalName(m)), "}", k + 1 < kNumMetrics ? "," : "",
                    "\n");
  }
  out += "  }\n}\n";
  return out;
}

std::string SummaryTable(const Summary& s, const std::string& title) {
  std::string out = absl::StrFormat(
      "%s: %d episodes (95%% intervals: t for means, t on the logit scale for the TTC ratio, Wilson "
      "for rates)\n",
      title, s.episodes);
  absl::StrAppendFormat(&out, "  %-26s %12s   %-27s\n", "metric", "mean", "95% interval");
  for (int k = 0; k < kNumMetrics; ++k) {
    const Metric m = static_cast<Metric>(k);
    const MeanCi& v = s.metric[k];
    std::string title_k = MetricTitle(m);
    if (m == Metric::kMinTtc) title_k = absl::StrFormat("minimum TTC (s, cap %g)", s.ttc_cap_s);
    absl::StrAppendFormat(&out, "  %-26s %12.4f   [%11.4f, %11.4f]\n", title_k, v.mean, v.lo, v.hi);
  }
  return out;
}

}  // namespace avdrl::evaluator
