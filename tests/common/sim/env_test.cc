// The episode protocol, the action, the rewards, and property tests over random rollouts.
#include "common/sim/env.h"

#include <cmath>
#include <limits>

#include "common/sim/pymath.h"
#include "common/sim/scripted_policy.h"
#include "gtest/gtest.h"
#include "test_scene.h"

namespace avdrl::sim {
namespace {

using testing::Ego;
using testing::MakeScene;
using testing::V;

SimParams Preset(bool offroad_terminal = true, int vehicles = 50) {
  proto::SimConfig c;
  c.set_lanes_count(3);
  c.set_vehicles_count(vehicles);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  c.set_duration_s(40);
  c.set_offroad_terminal(offroad_terminal);
  return *SimParams::FromProto(c);
}

TEST(Env, MapsTheActionAndHoldsItForThePolicyStep) {
  const SimParams p = Preset();
  HighwayEnv env(&p);
  env.ResetTo(MakeScene(p, {Ego(300, 4, 25)}));
  int substeps = 0;
  env.StepWith({0.5, -1.0}, [&](int64_t s) {
    ++substeps;
    EXPECT_EQ(s, substeps);
    EXPECT_DOUBLE_EQ(env.ego().accel_mps2, 2.5);  // lmap(0.5, [-1, 1], [-5, 5])
    EXPECT_DOUBLE_EQ(env.ego().steering_rad, -M_PI / 4);
  });
  EXPECT_EQ(substeps, 3);  // 15 Hz / 5 Hz
  // Out-of-range components are clipped to [-1, 1] first.
  env.Step({7.0, 0.0});
  EXPECT_DOUBLE_EQ(env.ego().accel_mps2, 5.0);
  EXPECT_DOUBLE_EQ(env.time_s(), 0.4);
}

TEST(Env, TruncatesAtTheTimeLimitAndTerminatesOnlyOnCrashOrOffRoad) {
  const SimParams p = Preset(true, 0);
  HighwayEnv env(&p);
  env.Reset(3);
  int steps = 0;
  StepResult r;
  do {
    r = env.Step(IdmEgoAction(env, 25));
    ++steps;
    if (steps < 200) {
      EXPECT_FALSE(r.truncated) << steps;
    }
  } while (!r.terminated && !r.truncated);
  EXPECT_EQ(steps, 200);  // 0.2 s accumulated 200 times reaches 40 s (40.00000000000003)
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(env.stats().length, 200);
}

TEST(Env, LeavingTheRoadTerminatesOnlyWhenConfigured) {
  for (bool offroad_terminal : {true, false}) {
    const SimParams p = Preset(offroad_terminal, 0);
    HighwayEnv env(&p);
    env.ResetTo(MakeScene(p, {Ego(300, 0, 25)}));
    StepResult r;
    int steps = 0;
    do {
      r = env.Step({0.0, -0.3});  // steer toward y < 0, off the road
      ++steps;
    } while (!r.terminated && steps < 30);
    EXPECT_FALSE(OnRoad(p, env.ego()));
    EXPECT_EQ(r.terminated, offroad_terminal);
    EXPECT_TRUE(env.stats().offroad);
    EXPECT_FALSE(env.stats().crashed);
  }
}

TEST(Env, CrashTerminatesAndTheSimulationRunsTheRemainingFrames) {
  const SimParams p = Preset(true, 0);
  HighwayEnv env(&p);
  env.ResetTo(MakeScene(p, {Ego(300, 4, 30), V{306, 4, 10}}));
  const StepResult r = env.Step({1.0, 0.0});
  EXPECT_TRUE(r.terminated);
  EXPECT_TRUE(env.ego().crashed);
  EXPECT_EQ(env.substeps(), 3);
  EXPECT_TRUE(env.stats().crashed);
  EXPECT_EQ(r.reward, 0.0);  // crash_reward
}

class PaperRewardTest : public ::testing::Test {
 protected:
  // The reward after one step of a hand-built scene, recomputed from the final state by hand.
  double Expected(const HighwayEnv& env, double steering, double ttc) const {
    const PaperRewardParams& r = env.params().paper;
    const Vehicle& e = env.ego();
    const double vx = e.speed_mps * std::cos(e.heading_rad);
    if (ttc < r.ttc_gate_s || vx < r.min_forward_speed_mps) return 0;
    const double r_v = std::exp(-std::pow((vx - r.desired_speed_mps) / 10, 2) / 10);
    const double r_y = std::exp(-std::pow(e.y_m - 4.0 * e.lane, 2) / 30);
    const double r_a = std::exp(-std::pow(3 * steering, 2));
    const int leader = env.traffic().NeighbourVehicles(0, e.lane).front;
    const double gap = leader == kNoVehicle ? std::numeric_limits<double>::infinity()
                                            : env.traffic().vehicles()[leader].x_m - e.x_m - 5;
    const double d_safe = 5 + 1.5 * vx;
    const double r_x = gap >= d_safe ? 1.0 : std::exp(-std::pow(gap - d_safe, 2) / (10 * d_safe));
    return 0.4 * r_v + 0.2 * r_y + 0.1 * r_a + 0.3 * r_x;
  }
  SimParams p_ = Preset(true, 0);
};

TEST_F(PaperRewardTest, EveryTermMatchesEquationTwoAndThree) {
  HighwayEnv env(&p_);
  // Leader inside d_safe, ego off the lane centre, steering non-zero: every term is below 1.
  env.ResetTo(MakeScene(p_, {Ego(300, 4.6, 26), V{330, 4, 25}}));
  const StepResult r = env.Step({0.0, 0.05});
  ASSERT_GT(r.ttc_s, 0.2);
  EXPECT_NEAR(r.reward, Expected(env, 0.05, r.ttc_s), 1e-12);
  EXPECT_LT(r.reward, 0.99);
  EXPECT_GT(r.reward, 0.5);
  // Alone at the desired speed in the lane centre, straight: every term is 1.
  HighwayEnv alone(&p_);
  alone.ResetTo(MakeScene(p_, {Ego(300, 4, 30)}));
  EXPECT_NEAR(alone.Step({0.0, 0.0}).reward, 1.0, 1e-12);
}

TEST_F(PaperRewardTest, GatesGiveZero) {
  // Forward speed below 20 m/s.
  HighwayEnv slow(&p_);
  slow.ResetTo(MakeScene(p_, {Ego(300, 4, 19)}));
  EXPECT_EQ(slow.Step({0.0, 0.0}).reward, 0.0);
  // TTC below 0.2 s: closing at 20 m/s with a 2.5 m gap.
  HighwayEnv close(&p_);
  close.ResetTo(MakeScene(p_, {Ego(300, 4, 35), V{312, 4, 10}}));
  const StepResult r = close.Step({0.0, 0.0});
  ASSERT_FALSE(close.ego().crashed);
  ASSERT_LT(r.ttc_s, 0.2);
  EXPECT_EQ(r.reward, 0.0);
}

TEST(HighwayEnvReward, MatchesTheCheckedValue) {
  proto::SimConfig c;
  c.set_lanes_count(3);
  c.set_vehicles_count(0);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  c.set_reward(proto::REWARD_HIGHWAY_ENV);
  const SimParams p = *SimParams::FromProto(c);
  HighwayEnv env(&p);
  env.ResetTo(MakeScene(p, {Ego(300, 8, 25)}));
  // Lane 2 of 3 at 25 m/s: (0.1 * 1 + 0.4 * 0.5 + 1) / 1.5 = 0.866667 (checked in highway-env).
  EXPECT_NEAR(env.Step({0.0, 0.0}).reward, 1.3 / 1.5, 1e-12);
}

// Property tests over random rollouts on the paper preset.
TEST(EnvProperties, RandomRolloutsKeepObservationsRewardsAndFlagsInBounds) {
  const SimParams p = Preset();
  Rng policy(99);
  int terminations = 0, truncations = 0;
  for (uint64_t seed = 0; seed < 12; ++seed) {
    HighwayEnv env(&p);
    env.Reset(seed);
    for (int step = 0; step < 400; ++step) {
      const EgoAction a = seed % 3 == 0 ? IdmEgoAction(env, 25)
                                        : EgoAction{policy.Uniform(-1, 1), policy.Uniform(-0.1, 0.1)};
      const StepResult r = env.Step(a);
      float o[kObsSize];
      env.Observe(o);
      for (float v : o) {
        ASSERT_TRUE(std::isfinite(v));
        ASSERT_GE(v, -1.0f);
        ASSERT_LE(v, 1.0f);
      }
      ASSERT_GE(r.reward, 0.0);
      ASSERT_LE(r.reward, 1.0 + 1e-12);
      const bool offroad = !OnRoad(p, env.ego());
      ASSERT_EQ(r.terminated, env.ego().crashed || offroad);
      ASSERT_EQ(r.truncated, env.time_s() >= p.duration_s);
      if (r.terminated || r.truncated) {
        terminations += r.terminated;
        truncations += r.truncated;
        env.ResetNext();
      }
    }
  }
  EXPECT_GT(terminations, 0);
  EXPECT_GT(truncations, 0);
}

}  // namespace
}  // namespace avdrl::sim
