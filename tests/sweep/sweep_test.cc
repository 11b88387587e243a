// avdrl_sweep's parts: sweep-file validation, the plan (grid order, random draws, validation of
// every trial's config), the median rule, the objective and the ranking. The runner end to end,
// with pruning and a resume after SIGKILL, is sweep_cli_test.sh.
#include "sweep/sweep.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "common/util/proto_io.h"
#include "gtest/gtest.h"

namespace avdrl::sweep {
namespace {

proto::SweepConfig Parse(const std::string& text) {
  proto::SweepConfig s;
  absl::Status st = ParseTextProto(text, "<test>", &s);
  EXPECT_TRUE(st.ok()) << st;
  return s;
}

std::string Error(const std::string& text) {
  return std::string(ValidateSweepConfig(Parse(text)).message());
}

constexpr char kBase[] = "base_preset: 'paper_baseline' ";

TEST(SweepConfigTest, RejectsBadSweepsNamingTheField) {
  EXPECT_EQ(Error(""), "give exactly one of base_config (a RunConfig file) or base_preset");
  EXPECT_EQ(Error("base_preset: 'a' base_config: 'b'"), "give exactly one of base_config (a RunConfig file) or base_preset");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { values: '1' }"), "parameter 1 has no field");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { field: 'ppo.gamma' }"),
            "parameter 1 (ppo.gamma): give values or min and max");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { field: 'ppo.gamma' values: '0.9' min: 0 max: 1 }"),
            "parameter 1 (ppo.gamma): give values or min/max, not both");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { field: 'ppo.gamma' min: 0.9 max: 1 }"),
            "parameter 1 (ppo.gamma): a min/max range needs search: SEARCH_RANDOM (grid search takes values)");
  EXPECT_EQ(Error(std::string(kBase) + "search: SEARCH_RANDOM parameter { field: 'ppo.gamma' min: 1 max: 0.9 }"),
            "parameter 1 (ppo.gamma): min and max must be finite with min < max, got [1, 0.9]");
  EXPECT_EQ(Error(std::string(kBase) + "search: SEARCH_RANDOM parameter { field: 'ppo.gamma' min: 0 max: inf }"),
            "parameter 1 (ppo.gamma): min and max must be finite with min < max, got [0, inf]");
  EXPECT_EQ(Error(std::string(kBase) + "search: SEARCH_RANDOM parameter { field: 'ppo.learning_rate' min: 0 max: 1 log: true }"),
            "parameter 1 (ppo.learning_rate): a log range needs min > 0");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { field: 'ppo.gamma' values: '1' } parameter { field: 'ppo.gamma' values: '1' }"),
            "parameter 2 (ppo.gamma): the field is varied twice");
  EXPECT_EQ(Error(std::string(kBase) + "trials: 0"), "trials must be in [1, 10000], got 0");
  EXPECT_EQ(Error(std::string(kBase) + "seeds: 1 seeds: 1"), "seeds lists a seed twice");
  EXPECT_EQ(Error(std::string(kBase) + "pruning { rung_fraction: 0.5 rung_fraction: 0.4 }"),
            "pruning.rung_fraction must increase within (0, 1), got 0.4");
  EXPECT_EQ(Error(std::string(kBase) + "pruning { rung_fraction: 1 }"),
            "pruning.rung_fraction must increase within (0, 1), got 1");
  EXPECT_NE(Error(std::string(kBase) + "objective { term { metric: 'speed' } }")
                .find("objective.term metric 'speed' is not an evaluator metric (ttc_below_1s_ratio, "),
            std::string::npos);
  EXPECT_EQ(Error(std::string(kBase) + "objective { term { metric: 'crash_rate' weight: nan } }"),
            "objective.term crash_rate: weight must be finite");
  EXPECT_EQ(Error(std::string(kBase) + "objective { max_crash_rate: 2 }"), "objective.max_crash_rate must be in [0, 1], got 2");
  EXPECT_EQ(Error(std::string(kBase) + "objective { episodes: 0 }"), "objective.episodes must be in [1, 1000000], got 0");
  EXPECT_EQ(Error(std::string(kBase) + "set: 'train.seed=3'"), "set 'train.seed=3': use the sweep's seeds field instead");
  EXPECT_EQ(Error(std::string(kBase) + "set: 'train.total_env_steps = 9'"),
            "set 'train.total_env_steps = 9': use the sweep's total_env_steps field instead");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { field: 'train.seed' values: '1' }"),
            "parameter 1 (train.seed): use the sweep's seeds field instead");
  EXPECT_EQ(Error(std::string(kBase) + "search: SEARCH_RANDOM"),
            "random search without parameters would train the same configuration `trials` times");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { field: 'ppo.gamma' values: '0.99' values: '0.990' }"),
            "parameter 1 (ppo.gamma): value '0.990' is listed twice");
  EXPECT_EQ(Error(std::string(kBase) + "parameter { field: 'ppo.learning_rate_schedule' values: 'LR_LINEAR' values: 'LR_LINEAR' }"),
            "parameter 1 (ppo.learning_rate_schedule): value 'LR_LINEAR' is listed twice");
  EXPECT_EQ(Error(std::string(kBase) + "search: SEARCH_RANDOM parameter { field: 'ppo.num_epochs' min: 0.2 max: 0.4 integer: true }"),
            "parameter 1 (ppo.num_epochs): the integer range [0.2, 0.4] holds no integer");
  EXPECT_TRUE(ValidateSweepConfig(Parse(kBase)).ok());
}

TEST(SweepPlanTest, RungsMustBeDistinctSteps) {
  absl::StatusOr<SweepPlan> plan =
      PlanSweep(Parse(std::string(kBase) + "total_env_steps: 3000 pruning { rung_fraction: 0.0001 }"), ".");
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.status().message(),
            "pruning.rung_fraction 0.0001 is 0 of 3000 env steps: not a distinct rung between 0 and the end");
  plan = PlanSweep(Parse(std::string(kBase) + "total_env_steps: 10 pruning { rung_fraction: 0.5 rung_fraction: 0.52 }"), ".");
  ASSERT_FALSE(plan.ok());
  EXPECT_NE(plan.status().message().find("0.52 is 5 of 10"), std::string::npos) << plan.status();
}

TEST(SweepPlanTest, GridCrossesValuesLastFastestTimesSeeds) {
  absl::StatusOr<SweepPlan> plan = PlanSweep(
      Parse(std::string(kBase) +
            "set: 'ppo.learning_rate_schedule=LR_LINEAR' "
            "parameter { field: 'model.log_std_init' values: '-1' values: '-2' } "
            "parameter { field: 'ppo.target_kl' values: '0.01' values: '0.02' values: '0.04' } "
            "seeds: 3 seeds: 7 total_env_steps: 4096 pruning { rung_fraction: 0.25 rung_fraction: 0.5 }"),
      ".");
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->configs, 6);
  ASSERT_EQ(plan->trials.size(), 12u);
  EXPECT_EQ(plan->rung_steps, (std::vector<int64_t>{1024, 2048}));
  const Trial& t = plan->trials[3];  // configuration 1, seed 7
  EXPECT_EQ(t.name, "c001-s7");
  EXPECT_EQ(t.config, 1);
  EXPECT_EQ(t.seed, 7u);
  EXPECT_EQ(t.sets, (std::vector<std::string>{"ppo.learning_rate_schedule=LR_LINEAR", "model.log_std_init=-1",
                                              "ppo.target_kl=0.02", "train.total_env_steps=4096"}));
  EXPECT_EQ(plan->trials[10].varied[0].second, "-2");
  EXPECT_EQ(plan->trials[10].varied[1].second, "0.04");
  absl::StatusOr<proto::RunConfig> rc = TrialRunConfig(*plan, t);
  ASSERT_TRUE(rc.ok()) << rc.status();
  EXPECT_EQ(rc->model().log_std_init(), -1.0f);
  EXPECT_EQ(rc->ppo().target_kl(), 0.02);
  EXPECT_EQ(rc->ppo().learning_rate_schedule(), proto::LR_LINEAR);
  EXPECT_EQ(rc->train().seed(), 7u);
  EXPECT_EQ(rc->train().total_env_steps(), 4096);
}

TEST(SweepPlanTest, UpdateThreadsIsTheLargestOfTheTrials) {
  // The paper presets update on 2 threads; a varied thread count counts at its largest.
  absl::StatusOr<SweepPlan> plan = PlanSweep(Parse("base_preset: 'paper_baseline' seeds: 0"), ".");
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->update_threads, 2);
  plan = PlanSweep(Parse("base_preset: 'paper_sb3_baseline' seeds: 0"), ".");
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->update_threads, 1);
  plan = PlanSweep(Parse("base_preset: 'paper_baseline' set: 'ppo.num_threads=1' seeds: 0"), ".");
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->update_threads, 1);
  plan = PlanSweep(Parse("base_preset: 'paper_sb3_baseline' "
                         "parameter { field: 'imitation.num_threads' values: '1' values: '3' } seeds: 0"),
                   ".");
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->update_threads, 3);
}

TEST(SweepPlanTest, SeedPlaceholderInFixedOverrides) {
  const std::string dir = ::testing::TempDir() + "/sweep_seed_placeholder";
  std::filesystem::create_directories(dir);
  for (const char* seed : {"0", "12"}) std::ofstream(dir + "/baseline-s" + seed + ".pb") << "x";
  absl::StatusOr<SweepPlan> plan = PlanSweep(
      Parse("base_preset: 'paper' set: 'train.expert_checkpoint=" + dir + "/baseline-s{seed}.pb' "
            "set: 'train.imitation_env_steps=200000' seeds: 0 seeds: 12"),
      ".");
  ASSERT_TRUE(plan.ok()) << plan.status();
  ASSERT_EQ(plan->trials.size(), 2u);
  EXPECT_EQ(plan->trials[0].sets[0], "train.expert_checkpoint=" + dir + "/baseline-s0.pb");
  EXPECT_EQ(plan->trials[1].sets[0], "train.expert_checkpoint=" + dir + "/baseline-s12.pb");
  EXPECT_EQ(plan->trials[1].name, "c000-s12");
  // A missing expert stops the plan, naming the trial.
  plan = PlanSweep(Parse("base_preset: 'paper' set: 'train.expert_checkpoint=" + dir + "/baseline-s{seed}.pb' "
                         "set: 'train.imitation_env_steps=200000' seeds: 0 seeds: 3"),
                   ".");
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.status().message(), "trial c000-s3: train.expert_checkpoint '" + dir +
                                         "/baseline-s3.pb' does not exist (relative paths are relative to the "
                                         "working directory)");
}

TEST(SweepPlanTest, RandomDrawsAreSeededAndInRange) {
  const std::string text = std::string(kBase) +
                           "search: SEARCH_RANDOM trials: 40 sweep_seed: 5 "
                           "parameter { field: 'ppo.learning_rate' min: 1e-5 max: 1e-3 log: true } "
                           "parameter { field: 'ppo.num_epochs' min: 1 max: 20 integer: true } "
                           "parameter { field: 'ppo.learning_rate_schedule' values: 'LR_CONSTANT' values: 'LR_LINEAR' }";
  absl::StatusOr<SweepPlan> a = PlanSweep(Parse(text), ".");
  absl::StatusOr<SweepPlan> b = PlanSweep(Parse(text), ".");
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_EQ(a->trials.size(), 40u);
  std::set<std::string> schedules;
  int below_1e4 = 0;
  for (size_t i = 0; i < a->trials.size(); ++i) {
    EXPECT_EQ(a->trials[i].sets, b->trials[i].sets);  // same sweep_seed, same draws
    const double lr = std::stod(a->trials[i].varied[0].second);
    EXPECT_GE(lr, 1e-5);
    EXPECT_LE(lr, 1e-3);
    below_1e4 += lr < 1e-4;
    const std::string epochs = a->trials[i].varied[1].second;
    EXPECT_EQ(epochs.find('.'), std::string::npos) << epochs;
    EXPECT_GE(std::stoi(epochs), 1);
    EXPECT_LE(std::stoi(epochs), 20);
    schedules.insert(a->trials[i].varied[2].second);
  }
  EXPECT_EQ(schedules.size(), 2u);
  // Log-uniform: half the draws below the geometric middle 1e-4 (binomial(40, 0.5): 8..32 is
  // beyond 4 sd).
  EXPECT_GT(below_1e4, 8);
  EXPECT_LT(below_1e4, 32);
  proto::SweepConfig other = Parse(text);
  other.set_sweep_seed(6);
  absl::StatusOr<SweepPlan> c = PlanSweep(other, ".");
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->trials[0].sets, c->trials[0].sets);
}

TEST(SweepPlanTest, ABadTrialFailsBeforeAnythingRunsNamingIt) {
  absl::StatusOr<SweepPlan> plan = PlanSweep(
      Parse(std::string(kBase) + "parameter { field: 'ppo.clip_range' values: '0.2' values: '20' }"), ".");
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.status().message(), "trial c001-s0: --set ppo.clip_range=20: ppo.clip_range must be in (0, 10], got 20");
  plan = PlanSweep(Parse(std::string(kBase) + "parameter { field: 'ppo.clip_rang' values: '0.2' }"), ".");
  ASSERT_FALSE(plan.ok());
  EXPECT_NE(plan.status().message().find("trial c000-s0: --set 'ppo.clip_rang=0.2': ppo has no field 'clip_rang'"),
            std::string::npos)
      << plan.status();
  plan = PlanSweep(Parse("base_config: 'no/such.pbtxt'"), "/nonexistent");
  ASSERT_FALSE(plan.ok());
  EXPECT_NE(plan.status().message().find("/nonexistent/no/such.pbtxt"), std::string::npos) << plan.status();
}

TEST(MedianRuleTest, HandComputed) {
  // Too few: 2 known values (this one included) < 3.
  PruneDecision d = MedianRule({5}, 1, 3);
  EXPECT_FALSE(d.prune);
  EXPECT_TRUE(std::isnan(d.median));
  d = MedianRule({5, 1}, 2, 3);  // median of {1, 5} = 3
  EXPECT_TRUE(d.prune);
  EXPECT_EQ(d.median, 3);
  d = MedianRule({5, 1}, 3, 3);  // equal to the median: kept
  EXPECT_FALSE(d.prune);
  d = MedianRule({4, 9, 1}, 3.9, 1);  // median 4
  EXPECT_TRUE(d.prune);
  EXPECT_EQ(d.median, 4);
  d = MedianRule({}, 1, 1);  // the first trial is never pruned
  EXPECT_FALSE(d.prune);
  // NaN (no finished training episode) counts as -inf.
  d = MedianRule({std::nan(""), std::nan(""), 2}, 0, 1);
  EXPECT_FALSE(d.prune);  // median -inf
  d = MedianRule({1, 2, 3}, std::nan(""), 1);
  EXPECT_TRUE(d.prune);
}

TEST(ObjectiveTest, DefaultIsReturnElseWeightedSum) {
  google::protobuf::Map<std::string, double> m;
  m["episode_return"] = 150;
  m["crash_rate"] = 0.1;
  m["distance_m"] = 800;
  proto::SweepObjective o;
  EXPECT_EQ(*Objective(o, m), 150);
  proto::SweepTerm* t = o.add_term();
  t->set_metric("distance_m");
  t->set_weight(0.5);
  t = o.add_term();
  t->set_metric("crash_rate");
  t->set_weight(-100);
  EXPECT_DOUBLE_EQ(*Objective(o, m), 400 - 10);
  o.add_term()->set_metric("lane_changes");
  EXPECT_FALSE(Objective(o, m).ok());
}

TEST(RankConfigsTest, FeasibleFirstThenInfeasibleThenUnevaluated) {
  absl::StatusOr<SweepPlan> plan = PlanSweep(
      Parse(std::string(kBase) + "parameter { field: 'ppo.gamma' values: '0.9' values: '0.95' values: '0.99' values: '0.999' } "
                                 "seeds: 0 seeds: 1 objective { max_crash_rate: 0.05 max_offroad_rate: 0.01 }"),
      ".");
  ASSERT_TRUE(plan.ok()) << plan.status();
  std::vector<proto::SweepTrialState> states(8);
  auto done = [&](int i, double obj, double crash, double off) {
    states[i].set_status(proto::SweepTrialState::DONE);
    states[i].set_objective(obj);
    (*states[i].mutable_metric())["crash_rate"] = crash;
    (*states[i].mutable_metric())["offroad_rate"] = off;
  };
  done(0, 200, 0.2, 0);   // c000: best objective, crashes (mean 0.1): infeasible
  done(1, 180, 0.0, 0);
  done(2, 100, 0.0, 0);   // c001: feasible, mean 110, sd of {100, 120}
  done(3, 120, 0.02, 0.01);
  done(4, 150, 0.04, 0);  // c002: one seed evaluated, one pruned
  states[5].set_status(proto::SweepTrialState::PRUNED);
  states[6].set_status(proto::SweepTrialState::PRUNED);  // c003: nothing evaluated
  states[7].set_status(proto::SweepTrialState::FAILED);
  const std::vector<ConfigResult> r = RankConfigs(*plan, states);
  ASSERT_EQ(r.size(), 4u);
  // c001: every seed evaluated and feasible; c000: every seed evaluated, infeasible; c002: the
  // best mean, but over the one seed that was not pruned; c003: nothing evaluated.
  EXPECT_EQ(r[0].config, 1);
  EXPECT_EQ(r[0].objective, 110);
  EXPECT_NEAR(r[0].objective_sd, std::sqrt(200.0), 1e-12);
  EXPECT_TRUE(r[0].feasible);
  EXPECT_EQ(r[1].config, 0);
  EXPECT_FALSE(r[1].feasible);
  EXPECT_EQ(r[2].config, 2);
  EXPECT_EQ(r[2].objective, 150);
  EXPECT_EQ(r[2].seeds_pruned, 1);
  EXPECT_EQ(r[3].config, 3);
  EXPECT_EQ(r[3].seeds_done, 0);
  EXPECT_EQ(r[3].seeds_failed, 1);
  EXPECT_EQ(r[3].rank, 4);
  const std::string csv = ResultsCsv(*plan, r);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "rank,config,seeds_done,seeds_pruned,seeds_failed,feasible,objective,objective_sd,ppo.gamma,"
            "ttc_below_1s_ratio,min_ttc_s,mean_speed_mps,distance_m,episode_return,length,lane_changes,crash_rate,"
            "offroad_rate");
  EXPECT_NE(csv.find("\n3,c002,1,1,0,1,150,0,0.99,"), std::string::npos) << csv;
  // A NaN objective (an evaluation without the metric) sorts last in its tier, never undefined.
  (*states[0].mutable_metric())["crash_rate"] = 0;  // c000 feasible: mean 190 beats c001's 110
  EXPECT_EQ(RankConfigs(*plan, states)[0].config, 0);
  states[0].set_objective(std::nan(""));
  states[1].set_objective(std::nan(""));
  const std::vector<ConfigResult> n = RankConfigs(*plan, states);
  EXPECT_EQ(n[0].config, 1);
  EXPECT_EQ(n[1].config, 0);
}

}  // namespace
}  // namespace avdrl::sweep
