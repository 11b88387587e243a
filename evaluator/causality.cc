#include "evaluator/causality.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/causal/ci_test.h"
#include "common/causal/correlation.h"
#include "common/causal/pag_format.h"
#include "common/causal/ts_icd.h"
#include "evaluator/metrics.h"

namespace avdrl::evaluator {
namespace {

// Longest accepted window (s): a day, far beyond any episode, small enough to count in steps.
constexpr double kMaxWindowS = 86400;

// Whether column `col` of the samples carries no information for the chosen correlation: no
// attention at all (CLEANN rejects sqrt(K_ii) <= kMinAttentionStd) or, for Pearson, a constant
// column. (A plain loop: GCC 12 warns falsely on Eigen's AVX-512 reductions here.)
bool Degenerate(const Eigen::MatrixXd& samples, Eigen::Index col, CausalCorrelation c) {
  const Eigen::Index n = samples.rows();
  if (n == 0) return true;
  double sum_sq = 0, lo = samples(0, col), hi = samples(0, col);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double v = samples(i, col);
    sum_sq += v * v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  if (c == CausalCorrelation::kAttention) return std::sqrt(sum_sq) <= causal::kMinAttentionStd;
  return lo == hi;
}

// The analysis common to both kinds. `samples` is (n x window * 7), column lag * 7 + slot.
void Analyze(const Eigen::MatrixXd& samples, int window, const CausalTraceOptions& options,
             SubtypeCausality* r) {
  const int n = static_cast<int>(samples.rows());
  r->samples = n;
  if (r->lane_changes == 0) {
    r->outcome = CausalOutcome::kNoLaneChanges;
    r->message = "no lane change of this subtype in the trace";
    return;
  }
  for (int slot = 0; slot < sim::kObsRows; ++slot) {
    bool degenerate = n == 0;
    for (int lag = 0; lag < window && !degenerate; ++lag) {
      degenerate = Degenerate(samples, lag * sim::kObsRows + slot, options.correlation);
    }
    (degenerate ? r->excluded_slots : r->slots).push_back(slot);
  }
  r->variables = CausalSlotNames(r->slots);
  const int d = static_cast<int>(r->slots.size());
  const int nodes = d * window;
  r->min_samples = nodes + 2;
  const std::string what = r->kind == CausalKind::kSpatial
                               ? absl::StrCat(n, " steps from ", r->lane_changes, " lane changes")
                               : absl::StrCat(n, " lane changes with t-2 and t inside their episode (of ",
                                              r->lane_changes, ")");
  if (d == 0) {
    r->outcome = CausalOutcome::kTooFewSamples;
    r->message = n == 0 ? absl::StrCat("no samples (", what, ")")
                        : absl::StrCat("no slot received attention in the ", what);
    return;
  }
  if (nodes < 2) {  // one node: no pair to test, no graph to draw
    r->outcome = CausalOutcome::kTooFewSamples;
    r->message = absl::StrCat("only one slot (", r->variables[0], ") received attention in the ", what,
                              "; a graph needs two");
    return;
  }
  if (n < r->min_samples) {
    r->outcome = CausalOutcome::kTooFewSamples;
    r->message = absl::StrCat(
        "too few samples: ", what, "; ", nodes, " nodes need at least ", r->min_samples,
        " so that every CI test has n - |Z| - 3 >= 1");
    return;
  }
  Eigen::MatrixXd x(n, nodes);  // the analysed columns in node order: lag-major, slots ascending
  for (int lag = 0; lag < window; ++lag) {
    for (int k = 0; k < d; ++k) x.col(lag * d + k) = samples.col(lag * sim::kObsRows + r->slots[k]);
  }
  absl::StatusOr<Eigen::MatrixXd> corr = options.correlation == CausalCorrelation::kAttention
                                             ? causal::AttentionCorrelation(x.transpose())
                                             : causal::PearsonCorrelation(x);
  if (!corr.ok()) {
    r->outcome = CausalOutcome::kFailed;
    r->message = absl::StrCat("the correlation failed: ", corr.status().message());
    return;
  }
  r->correlation = *corr;
  absl::StatusOr<causal::CausalAnalysis> analysis;
  if (r->kind == CausalKind::kSpatial) {
    analysis = causal::AnalyzeCorrelation(*corr, n, options.alpha, r->variables);
  } else if (absl::Status st = causal::ValidateCorrelationMatrix(*corr); !st.ok()) {
    analysis = st;
  } else {
    // The samples are already unrolled windows (one per lane change), so the library's
    // AnalyzeTimeSeries, which slides a window over one long series, does not apply.
    causal::PartialCorrelationTest ci(*corr, n, options.alpha);
    absl::StatusOr<causal::IcdResult> result = causal::RunTsIcd(d, window, &ci);
    if (!result.ok()) {
      analysis = result.status();
    } else {
      causal::CausalAnalysis a;
      a.algorithm = "ts-icd";
      a.names = causal::TemporalNodeNames(r->variables, window);
      a.result = *std::move(result);
      a.tests_per_size = ci.tests_per_size();
      a.tests = ci.records();
      a.alpha = options.alpha;
      a.num_samples = n;
      a.window = window;
      analysis = std::move(a);
    }
  }
  if (!analysis.ok()) {
    r->outcome = CausalOutcome::kFailed;
    r->message = absl::StrCat(r->kind == CausalKind::kSpatial ? "ICD" : "TS-ICD", " failed: ",
                              analysis.status().message());
    return;
  }
  r->analysis = *std::move(analysis);
  r->outcome = CausalOutcome::kOk;
}

}  // namespace

std::vector<std::string> CausalSlotNames(const std::vector<int>& slots) {
  std::vector<std::string> names;
  for (int s : slots) names.push_back(sim::kSlotNames[s]);
  return names;
}

const char* CausalCorrelationName(CausalCorrelation c) {
  return c == CausalCorrelation::kAttention ? "attention" : "pearson";
}

absl::StatusOr<CausalCorrelation> ParseCausalCorrelation(const std::string& text) {
  if (text == "attention") return CausalCorrelation::kAttention;
  if (text == "pearson") return CausalCorrelation::kPearson;
  return absl::InvalidArgumentError(
      absl::StrCat("--correlation must be 'attention' or 'pearson', got '", text, "'"));
}

const char* CausalKindName(CausalKind kind) {
  return kind == CausalKind::kSpatial ? "spatial" : "temporal";
}

const char* CausalOutcomeName(CausalOutcome outcome) {
  switch (outcome) {
    case CausalOutcome::kOk: return "ok";
    case CausalOutcome::kNoLaneChanges: return "no_lane_changes";
    case CausalOutcome::kTooFewSamples: return "too_few_samples";
    case CausalOutcome::kFailed: return "failed";
  }
  return "unknown";
}

CausalCollector::CausalCollector(const proto::TraceHeader& header, const CausalTraceOptions& options)
    : header_(header),
      options_(options),
      lanes_count_(header.sim().lanes_count()),
      dt_s_(header.policy_dt_s()) {
  reversal_steps_ = ReversalWindowSteps(options_.reversal_window_s, dt_s_);
  spatial_steps_ = static_cast<int>(std::lround(options_.spatial_window_s / dt_s_));
  temporal_steps_ = static_cast<int>(std::lround(options_.temporal_step_s / dt_s_));
}

absl::StatusOr<CausalCollector> CausalCollector::Create(const proto::TraceHeader& header,
                                                        const CausalTraceOptions& o) {
  const int heads = header.attention_heads();
  if (heads <= 0) {
    return absl::FailedPreconditionError(
        "the trace has no attention weights (an MLP baseline): the causal analysis needs an "
        "attention model's trace");
  }
  if (o.head < 1 || o.head > heads) {
    return absl::InvalidArgumentError(
        absl::StrCat("--head ", o.head, " is not a head of this model (heads 1..", heads, ")"));
  }
  if (!(o.alpha > 0.0 && o.alpha < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("--alpha must be in (0, 1), got ", o.alpha));
  }
  if (!(header.policy_dt_s() > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("the trace header's policy_dt_s is ", header.policy_dt_s(), ", not positive"));
  }
  if (!(o.reversal_window_s >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--reversal-window-s must be >= 0, got ", o.reversal_window_s));
  }
  for (const auto& [flag, value] : {std::pair<const char*, double>{"--spatial-window-s", o.spatial_window_s},
                                    {"--temporal-step-s", o.temporal_step_s},
                                    {"--reversal-window-s", o.reversal_window_s}}) {
    if (!std::isfinite(value) || value > kMaxWindowS) {
      return absl::InvalidArgumentError(
          absl::StrCat(flag, " must be a number of seconds up to ", kMaxWindowS, ", got ", value));
    }
  }
  CausalCollector c(header, o);
  if (!(o.spatial_window_s > 0.0) || c.spatial_steps_ < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--spatial-window-s ", o.spatial_window_s, " is shorter than one policy step (",
        header.policy_dt_s(), " s)"));
  }
  if (!(o.temporal_step_s > 0.0) || c.temporal_steps_ < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--temporal-step-s ", o.temporal_step_s, " is shorter than one policy step (",
        header.policy_dt_s(), " s)"));
  }
  return c;
}

void CausalCollector::AddEpisode(const proto::EpisodeTrace& ep) {
  ++episodes_;
  const int T = ep.steps_size();
  steps_ += T;
  const int head = options_.head - 1;
  auto weights = [&](int t) {
    std::array<double, sim::kObsRows> w{};
    const proto::TraceStep& s = ep.steps(t);
    for (int j = 0; j < sim::kObsRows; ++j) w[j] = s.attention(head * sim::kObsRows + j);
    return w;
  };
  const std::vector<int> lanes = LaneSequence(ep);
  for (const LaneChange& c : DetectLaneChanges(lanes, lanes_count_, reversal_steps_)) {
    const int event = events_++;
    const int type = Index(c.type);
    ++lane_changes_[type];
    // Spatial: back from the point while the ego is still in the source lane (so that the slots
    // keep their meaning), at most spatial_steps_ steps.
    int first = c.step;
    while (first > 0 && first > c.step - spatial_steps_ && lanes[first - 1] == c.from_lane) --first;
    for (int t = first; t < c.step; ++t) {
      CausalSpatialSample s;
      s.event = event;
      s.episode = ep.episode();
      s.step = t;
      s.rel_time_s = (t - c.step) * dt_s_;
      s.weight = weights(t);
      spatial_[type].push_back(s);
    }
    // Temporal: the point and temporal_steps_ before and after it, all with attention (steps
    // 0..T-1; the sample after the last step has none).
    const int before = c.step - temporal_steps_, after = c.step + temporal_steps_;
    if (before < 0 || after >= T) {
      ++temporal_outside_[type];
      continue;
    }
    CausalTemporalSample s;
    s.event = event;
    s.episode = ep.episode();
    s.step = c.step;
    s.weight[0] = weights(after);
    s.weight[1] = weights(c.step);
    s.weight[2] = weights(before);
    temporal_[type].push_back(s);
  }
}

SubtypeCausality AnalyzeSpatialCausality(const CausalCollector& collector, LaneChangeType type) {
  SubtypeCausality r;
  r.kind = CausalKind::kSpatial;
  r.type = type;
  r.lane_changes = collector.LaneChanges(type);
  const std::vector<CausalSpatialSample>& s = collector.spatial(type);
  Eigen::MatrixXd samples(static_cast<Eigen::Index>(s.size()), sim::kObsRows);
  for (size_t i = 0; i < s.size(); ++i) {
    for (int j = 0; j < sim::kObsRows; ++j) samples(static_cast<Eigen::Index>(i), j) = s[i].weight[j];
  }
  Analyze(samples, 1, collector.options(), &r);
  return r;
}

SubtypeCausality AnalyzeTemporalCausality(const CausalCollector& collector, LaneChangeType type) {
  SubtypeCausality r;
  r.kind = CausalKind::kTemporal;
  r.type = type;
  r.lane_changes = collector.LaneChanges(type);
  const std::vector<CausalTemporalSample>& s = collector.temporal(type);
  Eigen::MatrixXd samples(static_cast<Eigen::Index>(s.size()), kCausalTemporalWindow * sim::kObsRows);
  for (size_t i = 0; i < s.size(); ++i) {
    for (int lag = 0; lag < kCausalTemporalWindow; ++lag) {
      for (int j = 0; j < sim::kObsRows; ++j) {
        samples(static_cast<Eigen::Index>(i), lag * sim::kObsRows + j) = s[i].weight[lag][j];
      }
    }
  }
  Analyze(samples, kCausalTemporalWindow, collector.options(), &r);
  return r;
}

std::vector<SubtypeCausality> AnalyzeCausality(const CausalCollector& collector) {
  std::vector<SubtypeCausality> out;
  for (LaneChangeType t : kAllLaneChangeTypes) out.push_back(AnalyzeSpatialCausality(collector, t));
  for (LaneChangeType t : kAllLaneChangeTypes) out.push_back(AnalyzeTemporalCausality(collector, t));
  return out;
}

std::vector<std::string> CausalEdgeLines(const SubtypeCausality& r) {
  if (!r.analysis) return {};
  return causal::PagEdgeLines(r.analysis->result.pag, r.analysis->names);
}

}  // namespace avdrl::evaluator
