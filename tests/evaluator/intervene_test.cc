// Causal claims tested by intervention (evaluator/intervene.h): the replay check, the branches,
// the effect rates against hand counts, the ICD verdict rules, and the command's files.
#include "evaluator/intervene.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/util/files.h"
#include "evaluator/commands.h"
#include "evaluator/episode_runner.h"
#include "gtest/gtest.h"
#include "test_util.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;
using sim::InterventionKind;

// A 20 s episode on 3 lanes with traffic dense enough to fill the slots.
proto::SimConfig Sim() {
  proto::SimConfig s = test::SmallSim(20);
  s.set_vehicles_count(25);
  return s;
}

std::shared_ptr<EvalPolicy> Policy(uint64_t init_seed, int heads = 2) {
  auto p = EvalPolicy::Create(test::MakeCheckpoint(heads, init_seed, 7, Sim()), "test");
  EXPECT_TRUE(p.ok()) << p.status();
  return *p;
}

Trace Record(const EvalPolicy& policy, int episodes, uint64_t seed = 100) {
  Trace t;
  BatchOptions b;
  b.episode.seed = seed;
  b.episodes = episodes;
  t.header = MakeTraceHeader(policy, b);
  for (int k = 0; k < episodes; ++k) t.episodes.push_back(RunEpisode(policy, k, b.episode));
  return t;
}

// A freshly initialised policy (of the first init seeds tried) whose trace has lane changes.
struct Fixture {
  std::shared_ptr<EvalPolicy> policy;
  Trace trace;
  std::vector<BranchEvent> events;
  uint64_t init_seed = 0;
};
Fixture WithLaneChanges() {
  for (uint64_t s = 1; s <= 40; ++s) {
    Fixture f;
    f.init_seed = s;
    f.policy = Policy(s);
    f.trace = Record(*f.policy, 6);
    f.events = FindLaneChangeEvents(f.trace, 2);
    if (f.events.size() >= 2) return f;
  }
  ADD_FAILURE() << "no initialisation among 40 changes lanes";
  return {};
}

TEST(Intervene, BranchesReproduceTheTraceAndInterventionsChangeWhatThePolicySees) {
  const Fixture f = WithLaneChanges();
  ASSERT_FALSE(f.events.empty());
  InterveneOptions o;
  o.offsets_s = {0.4, 1};
  o.verdict_offset_s = 1;
  int interventions = 0, attention_changed = 0, controls = 0;
  for (const BranchEvent& e : f.events) {
    absl::StatusOr<std::vector<BranchRecord>> r =
        BranchLaneChange(*f.policy, f.trace.episodes[e.episode_index], e, o);
    ASSERT_TRUE(r.ok()) << r.status();  // includes: every control reproduced the lane change
    for (const BranchRecord& b : *r) {
      EXPECT_EQ(b.change_step, e.change.step);
      EXPECT_LT(b.branch_step, b.change_step);
      if (b.kind == InterventionKind::kNone) {
        ++controls;
        EXPECT_EQ(b.new_change_step, e.change.step);
        EXPECT_EQ(b.outcome, BranchOutcome::kUnchanged);
        continue;
      }
      ASSERT_GE(b.slot, 1);
      ASSERT_GE(b.vehicle, 1);
      if (!b.feasible) {
        EXPECT_NE(b.note.find("infeasible"), std::string::npos) << b.note;
        continue;
      }
      ++interventions;
      // The outcome follows from the matched lane change.
      if (b.new_change_step < 0) {
        EXPECT_EQ(b.outcome, BranchOutcome::kCancelled);
      } else if (b.new_change_step == b.change_step) {
        EXPECT_EQ(b.outcome, BranchOutcome::kUnchanged);
      }
      // Removing the vehicle of a slot changes the weight some head puts on that slot.
      if (b.kind == InterventionKind::kRemove) {
        double change = 0;
        for (int h = 0; h < 2; ++h) change += std::abs(b.d_attention[h * sim::kObsRows + b.slot]);
        attention_changed += change > 0;
      }
    }
  }
  EXPECT_GT(controls, 0);
  EXPECT_GT(interventions, 0);
  EXPECT_GT(attention_changed, 0);
}

TEST(Intervene, AReplayThatDoesNotMatchTheTraceIsRefusedNamingTheStep) {
  const Fixture f = WithLaneChanges();
  ASSERT_FALSE(f.events.empty());
  const BranchEvent& e = f.events[0];
  // Another initialisation drives differently from the first step on.
  const std::shared_ptr<EvalPolicy> other = Policy(f.init_seed + 1000);
  proto::EpisodeTrace ep = f.trace.episodes[e.episode_index];
  // Make the first observation differ even if the other policy happened to drive alike.
  ep.mutable_steps(0)->set_observation(3, ep.steps(0).observation(3) + 0.25f);
  for (const EvalPolicy* p : {f.policy.get(), other.get()}) {
    absl::StatusOr<std::vector<BranchRecord>> r = BranchLaneChange(*p, ep, e, {});
    ASSERT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
    EXPECT_NE(r.status().message().find("step 0"), std::string::npos) << r.status();
  }
}

BranchRecord Rec(InterventionKind kind, BranchOutcome outcome, bool feasible = true, double d_throttle = 0) {
  BranchRecord b;
  b.type = LaneChangeType::kRightFromMiddle;
  b.offset_s = 1;
  b.slot = sim::kSlotLeader;
  b.vehicle = 3;
  b.kind = kind;
  b.feasible = feasible;
  b.outcome = outcome;
  b.d_throttle = d_throttle;
  b.d_attention.assign(2 * sim::kObsRows, 0.0);
  b.d_attention[sim::kSlotLeader] = 0.3;                  // head 1
  b.d_attention[sim::kObsRows + sim::kSlotLeader] = -0.1; // head 2
  return b;
}

TEST(Intervene, EffectsCountOutcomesAndAverageTheChangesOverFeasibleBranches) {
  const std::vector<BranchRecord> branches = {
      Rec(InterventionKind::kNone, BranchOutcome::kUnchanged),  // controls are not effects
      Rec(InterventionKind::kRemove, BranchOutcome::kCancelled, true, 0.3),
      Rec(InterventionKind::kRemove, BranchOutcome::kDelayed, true, 0.0),
      Rec(InterventionKind::kRemove, BranchOutcome::kUnchanged, true, -0.6),
      Rec(InterventionKind::kRemove, BranchOutcome::kAdvanced, true, 0.1),
      Rec(InterventionKind::kRemove, BranchOutcome::kUnchanged, false, 9),  // infeasible
      Rec(InterventionKind::kFreeze, BranchOutcome::kUnchanged, true, 0.2)};
  const std::vector<EffectRow> rows = SummarizeEffects(branches, 2);
  ASSERT_EQ(rows.size(), 2u);
  const EffectRow& r = rows[0];
  EXPECT_EQ(r.kind, InterventionKind::kRemove);
  EXPECT_EQ(r.branches, 4);
  EXPECT_EQ(r.infeasible, 1);
  EXPECT_EQ(r.cancelled, 1);
  EXPECT_EQ(r.delayed, 1);
  EXPECT_EQ(r.advanced, 1);
  EXPECT_DOUBLE_EQ(r.changed.mean, 0.75);
  // Wilson 95% for 3 of 4, by hand: (p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n).
  const double z = 1.959963984540054, n = 4, p = 0.75;
  const double centre = (p + z * z / (2 * n)) / (1 + z * z / n);
  const double half = z * std::sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n);
  EXPECT_NEAR(r.changed.lo, centre - half, 1e-9);
  EXPECT_NEAR(r.changed.hi, centre + half, 1e-9);
  EXPECT_DOUBLE_EQ(r.cancelled_rate.mean, 0.25);
  EXPECT_NEAR(r.d_throttle, (0.3 + 0.0 - 0.6 + 0.1) / 4, 1e-12);
  ASSERT_EQ(r.d_attention_slot.size(), 2u);
  EXPECT_NEAR(r.d_attention_slot[0], 0.3, 1e-12);
  EXPECT_NEAR(r.d_attention_slot[1], -0.1, 1e-12);
  EXPECT_EQ(rows[1].kind, InterventionKind::kFreeze);
  EXPECT_EQ(rows[1].branches, 1);
  EXPECT_DOUBLE_EQ(rows[1].changed.mean, 0);
}

EffectRow Row(int slot, InterventionKind kind, int changed, int n) {
  EffectRow r;
  r.type = LaneChangeType::kRightFromMiddle;
  r.offset_s = 1;
  r.slot = slot;
  r.kind = kind;
  r.branches = n;
  r.changed = WilsonInterval(changed, n);
  return r;
}

TEST(Intervene, VerdictsFollowTheMarkAtTheSlotAndTheIntervals) {
  InterveneOptions o;
  o.verdict_offset_s = 1;
  o.effect_threshold = 0.1;
  o.min_branches = 5;
  const std::vector<EffectRow> effects = {
      Row(sim::kSlotLeader, InterventionKind::kRemove, 30, 40),     // clear effect
      Row(sim::kSlotLeader, InterventionKind::kFreeze, 0, 40),
      Row(sim::kSlotLeftLeader, InterventionKind::kRemove, 20, 40), // clear effect
      Row(sim::kSlotRightLeader, InterventionKind::kRemove, 0, 100),  // clear absence
      Row(sim::kSlotRightLeader, InterventionKind::kFaster, 1, 100),
      Row(sim::kSlotFollower, InterventionKind::kRemove, 1, 4),     // too few
      Row(sim::kSlotLeftFollower, InterventionKind::kRemove, 2, 10),  // interval straddles 0.1
  };
  const std::vector<std::string> edges = {
      "ego o-o leader",          // may cause, effect: confirmed
      "ego <-> left_leader",     // a latent common cause, not a cause: contradicted by the effect
      "ego o-> right_leader",    // arrowhead at the slot: no cause; no effect: confirmed
      "ego <-o follower",        // untested
      "ego <-- left_follower",   // inconclusive
      "right_leader --> ego",    // written the other way round: may cause; no effect: contradicted
      "leader <-> left_leader",  // not at the ego: ignored
  };
  const std::vector<IcdVerdict> v = JudgeIcdEdges(effects, 1, LaneChangeType::kRightFromMiddle, edges, o);
  ASSERT_EQ(v.size(), 6u);
  EXPECT_EQ(v[0].verdict, "confirmed");
  EXPECT_TRUE(v[0].icd_allows_cause);
  EXPECT_EQ(v[1].verdict, "contradicted");
  EXPECT_FALSE(v[1].icd_allows_cause);
  EXPECT_EQ(v[2].evidence, "no effect");
  EXPECT_EQ(v[2].verdict, "confirmed");
  EXPECT_EQ(v[3].verdict, "untested");
  EXPECT_EQ(v[4].verdict, "inconclusive");
  EXPECT_TRUE(v[5].icd_allows_cause);
  EXPECT_EQ(v[5].verdict, "contradicted");
  // Another offset's branches do not decide.
  o.verdict_offset_s = 2;
  EXPECT_EQ(JudgeIcdEdges(effects, 1, LaneChangeType::kRightFromMiddle, edges, o)[0].verdict, "untested");
}

TEST(Intervene, BadOptionsNameTheOption) {
  auto code_and_text = [](InterveneOptions o, const std::string& text) {
    const absl::Status s = ValidateInterveneOptions(o);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << text;
    EXPECT_NE(s.message().find(text), std::string::npos) << s;
  };
  InterveneOptions o;
  EXPECT_TRUE(ValidateInterveneOptions(o).ok());
  o.offsets_s = {1, -2};
  code_and_text(o, "--offsets-s");
  o = {};
  o.verdict_offset_s = 3;
  code_and_text(o, "--verdict-offset-s");
  o = {};
  o.kinds = {InterventionKind::kNone};
  code_and_text(o, "--kinds");
  o = {};
  o.after_s = 0;
  code_and_text(o, "--after-s");
  o = {};
  o.effect_threshold = 1;
  code_and_text(o, "--effect-threshold");
  o = {};
  o.params.shift_m = std::nan("");
  code_and_text(o, "shift_m");
}

TEST(Intervene, TheCommandWritesItsFilesAndLinksTheRunReport) {
  const Fixture f = WithLaneChanges();
  ASSERT_FALSE(f.events.empty());
  const std::string dir = test::TempDir("run");
  const std::string ckpt = dir + "/model.pb";
  {
    proto::Checkpoint c = test::MakeCheckpoint(2, f.init_seed, 7, Sim());
    std::ofstream os(ckpt, std::ios::binary);
    ASSERT_TRUE(c.SerializeToOstream(&os));
  }
  EvaluationOptions eo;
  eo.episodes = 6;
  eo.seed = 100;
  eo.threads = 1;
  eo.explain = false;
  eo.progress = false;
  std::ostringstream sink;
  ASSERT_TRUE(EvaluatePolicy(*f.policy, eo, dir, &sink).ok());

  InterveneCommandOptions c;
  c.checkpoint = ckpt;
  c.trace = dir;
  c.out_dir = dir + "/intervene";
  c.intervene.offsets_s = {1};
  c.intervene.verdict_offset_s = 1;
  c.intervene.threads = 2;
  c.intervene.progress = false;
  c.gnuplot = "/nonexistent/gnuplot";  // figures are optional
  c.dot_program = "/nonexistent/dot";
  std::ostringstream out;
  const absl::Status st = InterveneCommand(c, &out);
  ASSERT_TRUE(st.ok()) << st;
  for (const char* file : {"branches.csv", "effects.csv", "icd_verdicts.csv", "index.html"}) {
    EXPECT_TRUE(fs::exists(fs::path(c.out_dir) / file)) << file;
  }
  absl::StatusOr<std::string> branches = ReadFile(c.out_dir + "/branches.csv");
  ASSERT_TRUE(branches.ok());
  EXPECT_EQ(branches->rfind("event,episode,type_name,change_step,offset_s,branch_step,slot,vehicle,kind,", 0), 0u);
  EXPECT_NE(branches->find(",none,"), std::string::npos);
  absl::StatusOr<std::string> report = ReadFile(dir + "/index.html");
  ASSERT_TRUE(report.ok());
  EXPECT_NE(report->find(kInterventionSectionBegin), std::string::npos);
  EXPECT_NE(report->find("intervene/index.html"), std::string::npos);
  // Run twice: the section is replaced, not repeated.
  ASSERT_TRUE(InterveneCommand(c, &out).ok());
  report = ReadFile(dir + "/index.html");
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->find(kInterventionSectionBegin), report->rfind(kInterventionSectionBegin));
  // The run folder itself is refused as the output, and so is another model.
  c.out_dir = dir;
  EXPECT_EQ(InterveneCommand(c, &out).code(), absl::StatusCode::kInvalidArgument);
  c.out_dir = dir + "/intervene2";
  {
    proto::Checkpoint other = test::MakeCheckpoint(1, f.init_seed, 7, Sim());
    std::ofstream os(ckpt, std::ios::binary | std::ios::trunc);
    ASSERT_TRUE(other.SerializeToOstream(&os));
  }
  EXPECT_EQ(InterveneCommand(c, &out).code(), absl::StatusCode::kFailedPrecondition);
}

TEST(Intervene, AStochasticTraceIsRefused) {
  const std::string dir = test::TempDir("stochastic");
  const std::shared_ptr<EvalPolicy> p = Policy(1);
  const std::string ckpt = dir + "/model.pb";
  {
    proto::Checkpoint c = test::MakeCheckpoint(2, 1, 7, Sim());
    std::ofstream os(ckpt, std::ios::binary);
    ASSERT_TRUE(c.SerializeToOstream(&os));
  }
  EvaluationOptions eo;
  eo.episodes = 1;
  eo.stochastic = true;
  eo.explain = false;
  eo.progress = false;
  std::ostringstream sink;
  ASSERT_TRUE(EvaluatePolicy(*p, eo, dir, &sink).ok());
  InterveneCommandOptions c;
  c.checkpoint = ckpt;
  c.trace = dir;
  c.out_dir = dir + "/intervene";
  const absl::Status st = InterveneCommand(c, &sink);
  EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition) << st;
  EXPECT_NE(st.message().find("stochastic"), std::string::npos) << st;
}

}  // namespace
}  // namespace avdrl::evaluator
