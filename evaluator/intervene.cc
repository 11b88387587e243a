#include "evaluator/intervene.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "common/sim/observation.h"
#include "common/util/files.h"
#include "evaluator/causal_subcommand.h"
#include "evaluator/causality.h"
#include "evaluator/causality_report.h"
#include "evaluator/episode_runner.h"
#include "evaluator/gnuplot.h"
#include "evaluator/html_report.h"
#include "evaluator/metrics.h"
#include "evaluator/progress.h"
#include "spdlog/spdlog.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

constexpr char kIndexName[] = "index.html";
constexpr double kMaxSeconds = 600;

int Steps(double seconds, double dt_s) { return static_cast<int>(std::lround(seconds / dt_s)); }

// What one branch did from its branch point on.
struct BranchRun {
  std::vector<int> lanes;                // samples branch_step, branch_step + 1, ...
  std::vector<proto::TraceStep> steps;   // the policy's decisions, one per step run
  bool ended_badly = false;              // crashed or left the road
};

BranchRun RunBranch(const EvalPolicy& policy, sim::HighwayEnv env, int steps) {
  BranchRun run;
  PolicyDriver driver(policy, 0, /*stochastic=*/false);
  float obs[sim::kObsSize];
  run.lanes.push_back(env.ego().lane);
  for (int k = 0; k < steps; ++k) {
    env.Observe(obs);
    proto::TraceStep& step = run.steps.emplace_back();
    const sim::EgoAction action = driver.Decide(env, obs, &step);
    const sim::StepResult r = env.Step(action);
    run.lanes.push_back(env.ego().lane);
    if (r.terminated) {
      run.ended_badly = true;
      break;
    }
    if (r.truncated) break;
  }
  return run;
}

// The branch's lane change matching `change` (same source and target lane, after the branch
// point): the kept one closest to the original point, the earlier on a tie; -1 when none.
int MatchingChange(const std::vector<int>& before, const BranchRun& run, const LaneChange& change,
                   int branch_step, int lanes_count, int reversal_steps) {
  std::vector<int> lanes(before.begin(), before.begin() + branch_step);
  lanes.insert(lanes.end(), run.lanes.begin(), run.lanes.end());
  int best = -1;
  for (const LaneChange& c : DetectLaneChanges(lanes, lanes_count, reversal_steps)) {
    if (c.step <= branch_step || c.from_lane != change.from_lane || c.to_lane != change.to_lane) continue;
    if (best < 0 || std::abs(c.step - change.step) < std::abs(best - change.step)) best = c.step;
  }
  return best;
}

std::string Num(double v, int digits = 4) {
  return std::isfinite(v) ? absl::StrFormat("%.*g", digits, v) : std::string("nan");
}

std::string RateText(const MeanCi& r) {
  if (r.n == 0) return "n/a";
  return absl::StrFormat("%.2f [%.2f, %.2f]", r.mean, r.lo, r.hi);
}

}  // namespace

const char* BranchOutcomeName(BranchOutcome o) {
  switch (o) {
    case BranchOutcome::kUnchanged: return "unchanged";
    case BranchOutcome::kCancelled: return "cancelled";
    case BranchOutcome::kDelayed: return "delayed";
    case BranchOutcome::kAdvanced: return "advanced";
  }
  return "?";
}

absl::Status ValidateInterveneOptions(const InterveneOptions& o) {
  if (o.offsets_s.empty()) return absl::InvalidArgumentError("--offsets-s: give at least one offset");
  for (double s : o.offsets_s) {
    if (!(std::isfinite(s) && s > 0 && s <= kMaxSeconds)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--offsets-s: every offset must be a number of seconds in (0, ", kMaxSeconds, "], got ", s));
    }
  }
  if (o.kinds.empty()) return absl::InvalidArgumentError("--kinds: give at least one intervention");
  for (sim::InterventionKind k : o.kinds) {
    if (k == sim::InterventionKind::kNone) {
      return absl::InvalidArgumentError("--kinds: 'none' is the control, which always runs");
    }
  }
  if (absl::Status s = sim::ValidateInterventionParams(o.params); !s.ok()) return s;
  for (const auto& [flag, v] : {std::pair<const char*, double>{"--after-s", o.after_s},
                                {"--window-s", o.window_s},
                                {"--shift-tolerance-s", o.shift_tolerance_s},
                                {"--icd-spatial-window-s", o.icd_spatial_window_s}}) {
    if (!(std::isfinite(v) && v > 0 && v <= kMaxSeconds)) {
      return absl::InvalidArgumentError(
          absl::StrCat(flag, " must be a number of seconds in (0, ", kMaxSeconds, "], got ", v));
    }
  }
  if (!(std::isfinite(o.reversal_window_s) && o.reversal_window_s >= 0 && o.reversal_window_s <= kMaxSeconds)) {
    return absl::InvalidArgumentError(absl::StrCat("--reversal-window-s must be in [0, ", kMaxSeconds,
                                                   "], got ", o.reversal_window_s));
  }
  if (std::find(o.offsets_s.begin(), o.offsets_s.end(), o.verdict_offset_s) == o.offsets_s.end()) {
    return absl::InvalidArgumentError(absl::StrCat("--verdict-offset-s ", o.verdict_offset_s,
                                                   " is not one of --offsets-s (",
                                                   absl::StrJoin(o.offsets_s, ","), ")"));
  }
  if (!(o.effect_threshold > 0 && o.effect_threshold < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--effect-threshold must be in (0, 1), got ", o.effect_threshold));
  }
  if (!(o.icd_alpha > 0 && o.icd_alpha < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("--icd-alpha must be in (0, 1), got ", o.icd_alpha));
  }
  if (o.min_branches < 1) {
    return absl::InvalidArgumentError(absl::StrCat("--min-branches must be >= 1, got ", o.min_branches));
  }
  if (o.max_lane_changes < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-lane-changes must be >= 0 (0: all), got ", o.max_lane_changes));
  }
  if (o.threads < 0) return absl::InvalidArgumentError(absl::StrCat("--threads must be >= 0, got ", o.threads));
  return absl::OkStatus();
}

std::vector<BranchEvent> FindLaneChangeEvents(const Trace& trace, double reversal_window_s) {
  std::vector<BranchEvent> events;
  const int lanes_count = trace.header.sim().lanes_count();
  const int reversal = ReversalWindowSteps(reversal_window_s, trace.header.policy_dt_s());
  for (int e = 0; e < static_cast<int>(trace.episodes.size()); ++e) {
    for (const LaneChange& c : DetectLaneChanges(LaneSequence(trace.episodes[e]), lanes_count, reversal)) {
      events.push_back({static_cast<int>(events.size()), e, trace.episodes[e].episode(), c});
    }
  }
  return events;
}

absl::StatusOr<std::vector<BranchRecord>> BranchLaneChange(const EvalPolicy& policy,
                                                           const proto::EpisodeTrace& episode,
                                                           const BranchEvent& event,
                                                           const InterveneOptions& o) {
  if (policy.scripted() && *policy.scripted() == ScriptedDriver::kRandom) {
    return absl::FailedPreconditionError("interventions need a deterministic policy, not the random driver");
  }
  const sim::SimParams& p = policy.sim();
  const double dt = p.policy_dt_s;
  const int heads = policy.attention_heads();
  const int change_step = event.change.step;
  const int after = std::max(1, Steps(o.after_s, dt));
  const int window = std::max(1, Steps(o.window_s, dt));
  const int tolerance = std::max(1, Steps(o.shift_tolerance_s, dt));
  const int reversal = ReversalWindowSteps(o.reversal_window_s, dt);
  const std::vector<int> lanes = LaneSequence(episode);

  // Branch points, latest first is not needed: the replay snapshots each as it passes.
  std::map<int, double> points;  // branch step -> offset
  for (double offset : o.offsets_s) {
    const int b = change_step - Steps(offset, dt);
    if (b >= 0 && b < change_step) points.emplace(b, offset);
  }
  std::vector<BranchRecord> records;
  if (points.empty()) return records;

  // Replay the episode to the last branch point, checking every observation against the trace.
  const int last = points.rbegin()->first;
  sim::HighwayEnv env(&p);
  env.Reset(episode.seed());
  PolicyDriver driver(policy, 0, /*stochastic=*/false);
  float obs[sim::kObsSize];
  std::map<int, sim::HighwayEnv> snapshots;
  for (int t = 0; t <= last; ++t) {
    env.Observe(obs);
    if (absl::Status s = CheckReplayedObservation(episode, t, obs); !s.ok()) return s;
    if (points.count(t) > 0) snapshots.emplace(t, env);
    if (t == last) break;
    proto::TraceStep scratch;
    const sim::StepResult r = env.Step(driver.Decide(env, obs, &scratch));
    if (r.terminated || r.truncated) {
      return absl::FailedPreconditionError(absl::StrCat(
          "episode ", episode.episode(), ": the replay ended at step ", t, ", before the trace did"));
    }
  }

  const int lanes_count = p.lanes_count;
  for (const auto& [b, offset] : points) {
    const sim::HighwayEnv& at = snapshots.at(b);
    const int steps = change_step + after - b;
    const BranchRun control = RunBranch(policy, at, steps);
    const int control_change = MatchingChange(lanes, control, event.change, b, lanes_count, reversal);
    if (control_change != change_step) {
      return absl::InternalError(absl::StrCat(
          "episode ", episode.episode(), ": the unmodified branch from step ", b,
          " changes lane at step ", control_change, ", the trace at ", change_step,
          " (the replay is not deterministic)"));
    }
    auto base = [&](int slot, int vehicle, sim::InterventionKind kind) {
      BranchRecord r;
      r.event = event.event;
      r.episode = event.episode;
      r.type = event.change.type;
      r.change_step = change_step;
      r.offset_s = offset;
      r.branch_step = b;
      r.slot = slot;
      r.vehicle = vehicle;
      r.kind = kind;
      r.d_attention.assign(heads * sim::kObsRows, 0.0);
      return r;
    };
    BranchRecord c = base(0, -1, sim::InterventionKind::kNone);
    c.new_change_step = control_change;
    c.steps = static_cast<int>(control.steps.size());
    c.crashed = control.ended_badly;
    records.push_back(std::move(c));

    const sim::SlotVehicles slots = sim::FindSlots(p, at.traffic(), sim::HighwayEnv::kEgo);
    for (int slot = 1; slot < sim::kObsRows; ++slot) {
      if (slots[slot] == sim::kNoVehicle) continue;
      for (sim::InterventionKind kind : o.kinds) {
        BranchRecord r = base(slot, slots[slot], kind);
        sim::HighwayEnv branch = at;
        if (absl::Status s = sim::ApplyIntervention(&branch, slots[slot], kind, o.params); !s.ok()) {
          if (s.code() != absl::StatusCode::kFailedPrecondition) return s;
          r.feasible = false;
          r.note = std::string(s.message());
          records.push_back(std::move(r));
          continue;
        }
        const BranchRun run = RunBranch(policy, std::move(branch), steps);
        r.steps = static_cast<int>(run.steps.size());
        r.crashed = run.ended_badly;
        r.new_change_step = MatchingChange(lanes, run, event.change, b, lanes_count, reversal);
        if (r.new_change_step < 0) {
          r.outcome = BranchOutcome::kCancelled;
        } else if (r.new_change_step - change_step >= tolerance) {
          r.outcome = BranchOutcome::kDelayed;
        } else if (change_step - r.new_change_step >= tolerance) {
          r.outcome = BranchOutcome::kAdvanced;
        }
        const int n = std::min({window, static_cast<int>(run.steps.size()), static_cast<int>(control.steps.size())});
        for (int k = 0; k < n; ++k) {
          const proto::TraceStep& x = run.steps[k];
          const proto::TraceStep& y = control.steps[k];
          r.d_throttle += (static_cast<double>(x.throttle()) - y.throttle()) / n;
          r.d_steering += (static_cast<double>(x.steering()) - y.steering()) / n;
          for (int i = 0; i < heads * sim::kObsRows; ++i) {
            r.d_attention[i] += (static_cast<double>(x.attention(i)) - y.attention(i)) / n;
          }
        }
        records.push_back(std::move(r));
      }
    }
  }
  return records;
}

std::vector<EffectRow> SummarizeEffects(const std::vector<BranchRecord>& branches, int heads) {
  using Key = std::tuple<int, double, int, int>;
  struct Acc {
    EffectRow row;
    int changed = 0;
  };
  std::map<Key, Acc> acc;
  for (const BranchRecord& b : branches) {
    if (b.kind == sim::InterventionKind::kNone) continue;
    Acc& a = acc[Key{static_cast<int>(b.type), b.offset_s, b.slot, static_cast<int>(b.kind)}];
    EffectRow& r = a.row;
    r.type = b.type;
    r.offset_s = b.offset_s;
    r.slot = b.slot;
    r.kind = b.kind;
    r.d_attention_slot.resize(heads, 0.0);
    if (!b.feasible) {
      ++r.infeasible;
      continue;
    }
    ++r.branches;
    r.cancelled += b.outcome == BranchOutcome::kCancelled;
    r.delayed += b.outcome == BranchOutcome::kDelayed;
    r.advanced += b.outcome == BranchOutcome::kAdvanced;
    r.crashed += b.crashed;
    a.changed += b.outcome != BranchOutcome::kUnchanged;
    r.d_throttle += b.d_throttle;
    r.d_steering += b.d_steering;
    for (int h = 0; h < heads; ++h) r.d_attention_slot[h] += b.d_attention[h * sim::kObsRows + b.slot];
  }
  std::vector<EffectRow> rows;
  for (auto& [key, a] : acc) {
    EffectRow& r = a.row;
    r.changed = WilsonInterval(a.changed, r.branches);
    r.cancelled_rate = WilsonInterval(r.cancelled, r.branches);
    if (r.branches > 0) {
      r.d_throttle /= r.branches;
      r.d_steering /= r.branches;
      for (double& d : r.d_attention_slot) d /= r.branches;
    }
    rows.push_back(std::move(r));
  }
  return rows;
}

std::vector<IcdVerdict> JudgeIcdEdges(const std::vector<EffectRow>& effects, int head,
                                      LaneChangeType type, const std::vector<std::string>& edge_lines,
                                      const InterveneOptions& o) {
  std::vector<IcdVerdict> verdicts;
  for (const std::string& line : edge_lines) {
    const std::vector<std::string> t = absl::StrSplit(line, ' ', absl::SkipEmpty());
    if (t.size() != 3 || t[1].size() != 3) continue;
    std::string other;
    char mark_at_other = 0;
    if (t[0] == "ego") {
      other = t[2];
      mark_at_other = t[1][2];  // 'o', '>' or '-'
    } else if (t[2] == "ego") {
      other = t[0];
      mark_at_other = t[1][0] == '<' ? '>' : t[1][0];
    } else {
      continue;  // not at the ego
    }
    int slot = -1;
    for (int s = 1; s < sim::kObsRows; ++s) {
      if (other == sim::kSlotNames[s]) slot = s;
    }
    if (slot < 0) continue;
    IcdVerdict v;
    v.head = head;
    v.type = type;
    v.slot = slot;
    v.edge = line;
    v.icd_allows_cause = mark_at_other != '>';

    const EffectRow* strongest = nullptr;  // highest lower bound
    const EffectRow* weakest = nullptr;    // highest upper bound
    int tested = 0;
    bool all_below = true;
    for (const EffectRow& r : effects) {
      if (r.type != type || r.slot != slot || r.offset_s != o.verdict_offset_s) continue;
      if (r.branches < o.min_branches) continue;
      ++tested;
      if (strongest == nullptr || r.changed.lo > strongest->changed.lo) strongest = &r;
      if (weakest == nullptr || r.changed.hi > weakest->changed.hi) weakest = &r;
      all_below = all_below && r.changed.hi < o.effect_threshold;
    }
    auto describe = [&](const EffectRow* r) {
      return absl::StrFormat("%s: changed %s of %d branches", sim::InterventionKindName(r->kind),
                             RateText(r->changed), r->branches);
    };
    if (tested == 0) {
      v.evidence = "untested";
      v.detail = absl::StrFormat("fewer than %d feasible branches per kind at %g s", o.min_branches,
                                 o.verdict_offset_s);
    } else if (strongest->changed.lo > o.effect_threshold) {
      v.evidence = "effect";
      v.detail = describe(strongest);
    } else if (all_below) {
      v.evidence = "no effect";
      v.detail = describe(weakest);
    } else {
      v.evidence = "inconclusive";
      v.detail = describe(strongest);
    }
    if (v.evidence == "effect" || v.evidence == "no effect") {
      const bool effect = v.evidence == "effect";
      v.verdict = effect == v.icd_allows_cause ? "confirmed" : "contradicted";
    } else {
      v.verdict = v.evidence;
    }
    verdicts.push_back(std::move(v));
  }
  return verdicts;
}

namespace {

std::string BranchesCsv(const std::vector<BranchRecord>& branches, int heads) {
  std::vector<std::string> header = {"event", "episode", "type_name", "change_step", "offset_s",
                                     "branch_step", "slot", "vehicle", "kind", "feasible", "outcome",
                                     "new_change_step", "crashed", "steps", "d_throttle", "d_steering"};
  for (int h = 1; h <= heads; ++h) {
    for (int s = 0; s < sim::kObsRows; ++s) header.push_back(absl::StrCat("d_att_h", h, "_", sim::kSlotNames[s]));
  }
  header.push_back("note");
  std::string out = absl::StrCat(absl::StrJoin(header, ","), "\n");
  for (const BranchRecord& b : branches) {
    std::vector<std::string> row = {
        absl::StrCat(b.event), absl::StrCat(b.episode), LaneChangeTypeName(b.type),
        absl::StrCat(b.change_step), Num(b.offset_s), absl::StrCat(b.branch_step),
        b.kind == sim::InterventionKind::kNone ? "none" : sim::kSlotNames[b.slot],
        absl::StrCat(b.vehicle), sim::InterventionKindName(b.kind), b.feasible ? "1" : "0",
        b.feasible ? BranchOutcomeName(b.outcome) : "infeasible", absl::StrCat(b.new_change_step),
        b.crashed ? "1" : "0", absl::StrCat(b.steps), Num(b.d_throttle, 6), Num(b.d_steering, 6)};
    for (double d : b.d_attention) row.push_back(Num(d, 6));
    row.push_back(absl::StrCat("\"", absl::StrReplaceAll(b.note, {{"\"", "'"}}), "\""));
    absl::StrAppend(&out, absl::StrJoin(row, ","), "\n");
  }
  return out;
}

std::string EffectsCsv(const std::vector<EffectRow>& rows, int heads) {
  std::vector<std::string> header = {"type_name", "offset_s", "slot", "kind", "branches", "infeasible",
                                     "cancelled", "delayed", "advanced", "crashed", "changed_rate",
                                     "changed_lo", "changed_hi", "cancelled_rate", "cancelled_lo",
                                     "cancelled_hi", "d_throttle", "d_steering"};
  for (int h = 1; h <= heads; ++h) header.push_back(absl::StrCat("d_att_h", h, "_on_slot"));
  std::string out = absl::StrCat(absl::StrJoin(header, ","), "\n");
  for (const EffectRow& r : rows) {
    std::vector<std::string> row = {
        LaneChangeTypeName(r.type), Num(r.offset_s), sim::kSlotNames[r.slot],
        sim::InterventionKindName(r.kind), absl::StrCat(r.branches), absl::StrCat(r.infeasible),
        absl::StrCat(r.cancelled), absl::StrCat(r.delayed), absl::StrCat(r.advanced),
        absl::StrCat(r.crashed), Num(r.changed.mean, 6), Num(r.changed.lo, 6), Num(r.changed.hi, 6),
        Num(r.cancelled_rate.mean, 6), Num(r.cancelled_rate.lo, 6), Num(r.cancelled_rate.hi, 6),
        Num(r.d_throttle, 6), Num(r.d_steering, 6)};
    for (double d : r.d_attention_slot) row.push_back(Num(d, 6));
    absl::StrAppend(&out, absl::StrJoin(row, ","), "\n");
  }
  return out;
}

std::string VerdictsCsv(const std::vector<IcdVerdict>& verdicts) {
  std::string out = "head,type_name,slot,edge,icd_allows_cause,evidence,verdict,detail\n";
  for (const IcdVerdict& v : verdicts) {
    absl::StrAppend(&out, v.head, ",", LaneChangeTypeName(v.type), ",", sim::kSlotNames[v.slot], ",",
                    v.edge, ",", v.icd_allows_cause ? 1 : 0, ",", v.evidence, ",", v.verdict, ",\"",
                    v.detail, "\"\n");
  }
  return out;
}

// Runs BranchLaneChange over the events on `threads` workers; results in event order.
absl::StatusOr<std::vector<BranchRecord>> BranchAll(const EvalPolicy& policy, const Trace& trace,
                                                    const std::vector<BranchEvent>& events,
                                                    const InterveneOptions& o) {
  const int total = static_cast<int>(events.size());
  const int threads = std::clamp(o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency()),
                                 1, std::max(total, 1));
  std::vector<std::optional<absl::StatusOr<std::vector<BranchRecord>>>> results(total);
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::mutex mu;
  std::condition_variable cv;
  int done = 0;
  auto worker = [&] {
    while (!failed.load()) {
      const int i = next.fetch_add(1);
      if (i >= total) break;
      auto r = BranchLaneChange(policy, trace.episodes[events[i].episode_index], events[i], o);
      if (!r.ok()) failed = true;
      {
        std::lock_guard<std::mutex> lock(mu);
        results[i] = std::move(r);
        ++done;
      }
      cv.notify_one();
    }
  };
  std::vector<std::thread> pool;
  for (int i = 0; i < threads; ++i) pool.emplace_back(worker);
  {
    ProgressBar bar("intervene", total, o.progress, stderr, "lane changes");
    std::unique_lock<std::mutex> lock(mu);
    while (done < total && !failed.load()) {
      cv.wait_for(lock, std::chrono::milliseconds(100));
      bar.Update(done);
    }
    bar.Update(done);
  }
  for (std::thread& t : pool) t.join();
  std::vector<BranchRecord> all;
  for (auto& r : results) {
    if (!r.has_value()) continue;
    if (!r->ok()) return r->status();
    for (BranchRecord& b : **r) all.push_back(std::move(b));
  }
  return all;
}

// A histogram of the changed-rate per slot, one bar per kind, with Wilson intervals, at one offset.
absl::Status SlotFigure(FigureRenderer* renderer, const std::string& dir, const std::vector<EffectRow>& effects,
                        LaneChangeType type, const InterveneOptions& o, Figure* figure) {
  const std::string name = absl::StrCat("effects_", LaneChangeTypeName(type));
  std::string data = "slot";
  for (sim::InterventionKind k : o.kinds) {
    const char* n = sim::InterventionKindName(k);
    absl::StrAppend(&data, ",", n, ",", n, "_lo,", n, "_hi");
  }
  data += "\n";
  for (int s = 1; s < sim::kObsRows; ++s) {
    std::string row = sim::kSlotNames[s];
    bool any = false;
    for (sim::InterventionKind k : o.kinds) {
      const EffectRow* hit = nullptr;
      for (const EffectRow& r : effects) {
        if (r.type == type && r.slot == s && r.kind == k && r.offset_s == o.verdict_offset_s && r.branches > 0) hit = &r;
      }
      if (hit != nullptr) {
        any = true;
        absl::StrAppend(&row, ",", Num(hit->changed.mean), ",", Num(hit->changed.lo), ",", Num(hit->changed.hi));
      } else {
        absl::StrAppend(&row, ",nan,nan,nan");
      }
    }
    if (any) absl::StrAppend(&data, row, "\n");
  }
  const std::string csv = name + ".csv";
  if (absl::Status s = WriteFileAtomic((fs::path(dir) / csv).string(), data); !s.ok()) return s;
  figure->name = name;
  figure->title = absl::StrFormat("%s: lane change changed by the intervention (%g s before)",
                                  LaneChangeTypeTitle(type), o.verdict_offset_s);
  figure->caption = "Fraction of branches whose lane change was cancelled, delayed or advanced, per "
                    "slot and intervention, with 95% Wilson intervals.";
  figure->data_files = {csv};
  std::string plot;
  for (size_t i = 0; i < o.kinds.size(); ++i) {
    const int c = 2 + 3 * static_cast<int>(i);
    absl::StrAppend(&plot, i == 0 ? "plot " : ", ", GnuplotQuote(csv), " using ", c, ":", c + 1, ":",
                    c + 2, i == 0 ? ":xtic(1)" : "", " title ",
                    GnuplotQuote(sim::InterventionKindName(o.kinds[i])));
  }
  const std::string commands = absl::StrCat(
      "reset\nset datafile separator ','\nset datafile missing 'nan'\nset key autotitle columnhead\n"
      "set style data histograms\nset style histogram errorbars gap 2 lw 1\n"
      "set style fill solid 0.7 border -1\nset yrange [0:1]\nset ylabel 'P(lane change changed)'\n"
      "set grid ytics\nset key outside right top\n",
      plot, "\n");
  return renderer->Render(dir, commands, {1000, 500}, figure);
}

}  // namespace

absl::Status InterveneCommand(const InterveneCommandOptions& c, std::ostream* out) {
  const InterveneOptions& o = c.intervene;
  if (c.checkpoint.empty()) return absl::InvalidArgumentError("--checkpoint FILE is required");
  if (c.trace.empty()) return absl::InvalidArgumentError("--trace DIR|FILE is required");
  if (c.out_dir.empty()) return absl::InvalidArgumentError("--out DIR is required");
  if (absl::Status s = ValidateInterveneOptions(o); !s.ok()) return s;
  const std::string trace_path = ResolveTracePath(c.trace);
  std::error_code ec;
  const fs::path run_dir = NormalPath(fs::is_directory(c.trace, ec) ? fs::path(c.trace)
                                                                    : fs::path(trace_path).parent_path());
  const fs::path out_dir = NormalPath(c.out_dir);
  if (out_dir == run_dir) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--out '", c.out_dir, "' is the run folder itself, whose index.html is the run's report; "
        "use a folder inside it, e.g. '", (fs::path(c.out_dir) / "intervene").string(), "'"));
  }
  absl::StatusOr<Trace> trace = ReadTrace(trace_path);
  if (!trace.ok()) return trace.status();
  const proto::TraceHeader& header = trace->header;
  if (header.stochastic()) {
    return absl::FailedPreconditionError(
        "the trace was recorded with sampled actions (--stochastic); interventions compare "
        "deterministic branches: record it with mean actions");
  }
  absl::StatusOr<proto::Checkpoint> checkpoint = ReadCheckpointFile(c.checkpoint);
  if (!checkpoint.ok()) return checkpoint.status();
  absl::StatusOr<std::shared_ptr<EvalPolicy>> policy =
      EvalPolicy::Create(*std::move(checkpoint), absl::StrCat("checkpoint '", c.checkpoint, "'"), header.sim());
  if (!policy.ok()) return policy.status();
  const int heads = (*policy)->attention_heads();
  if (heads != header.attention_heads()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "checkpoint '", c.checkpoint, "' has ", heads, " attention heads, the trace ",
        header.attention_heads(), ": not the policy that recorded it"));
  }
  const double dt = (*policy)->sim().policy_dt_s;
  for (double s : o.offsets_s) {
    if (Steps(s, dt) < 1) {
      return absl::InvalidArgumentError(absl::StrCat("--offsets-s: ", s, " s is less than half a policy step (",
                                                     dt, " s)"));
    }
  }
  std::vector<int> icd_heads = o.icd_heads;
  if (icd_heads.empty()) {
    for (int h = 1; h <= heads; ++h) icd_heads.push_back(h);
  }
  for (int h : icd_heads) {
    if (h < 1 || h > heads) {
      return absl::InvalidArgumentError(absl::StrCat("--icd-head ", h, " is not a head of this model (",
                                                     heads == 0 ? "it has none" : absl::StrCat("1..", heads), ")"));
    }
  }

  std::vector<BranchEvent> events = FindLaneChangeEvents(*trace, o.reversal_window_s);
  const int found = static_cast<int>(events.size());
  if (o.max_lane_changes > 0 && found > o.max_lane_changes) events.resize(o.max_lane_changes);
  spdlog::info("intervene: {} lane changes in {} episodes{}; {} offsets, {} interventions per slot",
               found, trace->episodes.size(),
               events.size() < static_cast<size_t>(found) ? absl::StrCat(", branching the first ", events.size()) : "",
               o.offsets_s.size(), o.kinds.size());
  absl::StatusOr<std::vector<BranchRecord>> branches = BranchAll(**policy, *trace, events, o);
  if (!branches.ok()) return branches.status();
  const std::vector<EffectRow> effects = SummarizeEffects(*branches, heads);

  fs::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", c.out_dir, "': ", ec.message()));
  const std::string dir = out_dir.string();
  if (absl::Status s = WriteFileAtomic((out_dir / "branches.csv").string(), BranchesCsv(*branches, heads)); !s.ok()) return s;
  if (absl::Status s = WriteFileAtomic((out_dir / "effects.csv").string(), EffectsCsv(effects, heads)); !s.ok()) return s;

  // ICD (spatial and temporal) per chosen head, its graphs, and the verdicts on its ego edges.
  std::vector<IcdVerdict> verdicts;
  std::map<std::pair<int, int>, std::string> icd_text;  // (head, type) -> spatial edges or outcome
  for (int h : icd_heads) {
    CausalTraceOptions co;
    co.head = h;
    co.alpha = o.icd_alpha;
    co.spatial_window_s = o.icd_spatial_window_s;
    co.reversal_window_s = o.reversal_window_s;
    absl::StatusOr<CausalCollector> collector = CausalCollector::Create(header, co);
    if (!collector.ok()) return collector.status();
    for (const proto::EpisodeTrace& ep : trace->episodes) collector->AddEpisode(ep);
    const std::vector<SubtypeCausality> results = AnalyzeCausality(*collector);
    HtmlReport scratch("");
    if (absl::Status s = WriteCausality(*collector, results, (out_dir / absl::StrCat("icd_head", h)).string(),
                                        c.dot_program, &scratch, "");
        !s.ok()) {
      return s;
    }
    for (const SubtypeCausality& r : results) {
      if (r.kind != CausalKind::kSpatial) continue;
      const std::vector<std::string> lines = CausalEdgeLines(r);
      icd_text[{h, static_cast<int>(r.type)}] =
          r.outcome != CausalOutcome::kOk ? r.message : (lines.empty() ? "no edges" : absl::StrJoin(lines, "; "));
      for (IcdVerdict& v : JudgeIcdEdges(effects, h, r.type, lines, o)) verdicts.push_back(std::move(v));
    }
  }
  if (absl::Status s = WriteFileAtomic((out_dir / "icd_verdicts.csv").string(), VerdictsCsv(verdicts)); !s.ok()) return s;

  // The report.
  int feasible = 0, infeasible = 0, controls = 0;
  for (const BranchRecord& b : *branches) {
    if (b.kind == sim::InterventionKind::kNone) {
      ++controls;
    } else {
      (b.feasible ? feasible : infeasible) += 1;
    }
  }
  HtmlReport report("avdrl interventions");
  report.Section("Interventions");
  report.Paragraph(absl::StrFormat(
      "Checkpoint %s, trace %s: %d lane changes (of %d found), branched %s s before each lane-change "
      "point; %d unmodified branches (each reproduced the trace's lane change exactly), %d intervened "
      "branches, %d infeasible moves. A branch runs to %g s after the original point; a lane change "
      "moved by %g s or more counts as delayed or advanced. Interventions: %s (move %g m, speed %g "
      "m/s). Verdicts use the branches %g s before the point: an effect when some intervention's "
      "95%% Wilson interval of P(changed) lies above %g, no effect when every one lies below it.",
      c.checkpoint, trace_path, static_cast<int>(events.size()), found, absl::StrJoin(o.offsets_s, ", "),
      controls, feasible, infeasible, o.after_s, o.shift_tolerance_s,
      absl::StrJoin(o.kinds, ", ", [](std::string* s, sim::InterventionKind k) { s->append(sim::InterventionKindName(k)); }),
      o.params.shift_m, o.params.speed_delta_mps, o.verdict_offset_s, o.effect_threshold));
  report.Links({{"branches.csv: every branch", "branches.csv"},
                {"effects.csv: rates per subtype, offset, slot and intervention", "effects.csv"},
                {"icd_verdicts.csv: each ICD edge at the ego against the interventions", "icd_verdicts.csv"}});
  HtmlTable vt;
  vt.caption = "ICD edges at the ego (spatial) against the interventions";
  vt.header = {"head", "lane change", "edge", "ICD says the slot may cause", "interventions", "verdict", "decided by"};
  for (const IcdVerdict& v : verdicts) {
    vt.rows.push_back({absl::StrCat(v.head), LaneChangeTypeTitle(v.type), v.edge, v.icd_allows_cause ? "yes" : "no",
                       v.evidence, v.verdict, v.detail});
  }
  if (vt.rows.empty()) {
    report.Paragraph(heads == 0 ? "The model has no attention, so there is no ICD to test."
                                : "No ICD edge at the ego in any subtype.");
  } else {
    report.Table(vt);
  }

  FigureRenderer renderer(c.gnuplot);
  for (LaneChangeType type : kAllLaneChangeTypes) {
    int n = 0;
    for (const BranchEvent& e : events) n += e.change.type == type;
    if (n == 0) continue;
    report.Subsection(absl::StrFormat("%s (%d lane changes)", LaneChangeTypeTitle(type), n));
    // The ICD and TS-ICD graphs of the subtype, beside the effects.
    std::string graphs;
    for (int h : icd_heads) {
      for (const char* kind : {"spatial", "temporal"}) {
        const std::string png = absl::StrCat("icd_head", h, "/", kind, "_", LaneChangeTypeName(type), "/pag.png");
        if (fs::exists(out_dir / png, ec)) {
          absl::StrAppend(&graphs, "<figure style=\"display:inline-block;margin:4px\"><a href=\"", png,
                          "\"><img src=\"", png, "\" style=\"max-height:260px\" alt=\"", kind, " head ", h,
                          "\"></a><figcaption>", kind == std::string("spatial") ? "ICD" : "TS-ICD",
                          ", head ", h, "</figcaption></figure>");
        }
      }
      auto it = icd_text.find({h, static_cast<int>(type)});
      if (it != icd_text.end()) report.Paragraph(absl::StrCat("ICD, head ", h, ": ", it->second));
    }
    if (!graphs.empty()) report.Html(absl::StrCat("<div>", graphs, "</div>"));
    Figure fig;
    if (absl::Status s = SlotFigure(&renderer, dir, effects, type, o, &fig); !s.ok() && fig.name.empty()) return s;
    report.AddFigure(fig);
    HtmlTable t;
    t.caption = absl::StrFormat("Branches %g s before the point", o.verdict_offset_s);
    t.header = {"slot", "intervention", "branches", "infeasible", "cancelled", "delayed", "advanced",
                "P(changed) [95% CI]", "d throttle", "d steering"};
    for (int h = 1; h <= heads; ++h) t.header.push_back(absl::StrCat("d attention h", h, " on slot"));
    for (const EffectRow& r : effects) {
      if (r.type != type || r.offset_s != o.verdict_offset_s) continue;
      std::vector<std::string> row = {sim::kSlotNames[r.slot], sim::InterventionKindName(r.kind),
                                      absl::StrCat(r.branches), absl::StrCat(r.infeasible),
                                      absl::StrCat(r.cancelled), absl::StrCat(r.delayed),
                                      absl::StrCat(r.advanced), RateText(r.changed),
                                      Num(r.d_throttle, 3), Num(r.d_steering, 3)};
      for (double d : r.d_attention_slot) row.push_back(Num(d, 3));
      t.rows.push_back(std::move(row));
    }
    report.Table(t);
  }
  const std::string index = (out_dir / kIndexName).string();
  if (absl::Status s = WriteFileAtomic(index, report.Render()); !s.ok()) return s;

  if (out != nullptr) {
    *out << absl::StrFormat("intervene: %d lane changes, %d branches (%d infeasible), %d ICD edges judged\n",
                            static_cast<int>(events.size()), feasible, infeasible, static_cast<int>(verdicts.size()));
    for (const IcdVerdict& v : verdicts) {
      *out << absl::StrFormat("  head %d %-22s %-26s %-12s %s (%s)\n", v.head, LaneChangeTypeName(v.type), v.edge,
                              v.verdict, v.evidence, v.detail);
    }
    *out << "report: " << index << "\n" << std::flush;
  }

  // The run's own report, when the output folder is inside the run folder.
  const std::string href = fs::path(index).lexically_relative(run_dir).generic_string();
  HtmlReport frag("");
  frag.Section("Interventions");
  frag.Paragraph(absl::StrFormat(
      "%d lane changes branched %s s before their points; %d intervened branches "
      "(written by avdrl-evaluator intervene; rerun it after regenerating this report).",
      static_cast<int>(events.size()), absl::StrJoin(o.offsets_s, ", "), feasible));
  frag.Links({{"the interventions report: effects, figures, ICD verdicts", href}});
  frag.Table(vt);
  if (absl::Status st = LinkFromRunReport(
          run_dir, out_dir, absl::StrCat(kInterventionSectionBegin, "\n", frag.body(), kInterventionSectionEnd, "\n"),
          kInterventionSectionBegin, kInterventionSectionEnd);
      !st.ok()) {
    return st;
  }
  return absl::OkStatus();
}

}  // namespace avdrl::evaluator
