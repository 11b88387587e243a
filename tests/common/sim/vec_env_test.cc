// The vectorised environment: seeding, auto-reset, and bit-identical determinism.
#include "common/sim/vec_env.h"

#include <cstring>
#include <vector>

#include "gtest/gtest.h"

namespace avdrl::sim {
namespace {

SimParams Preset() {
  proto::SimConfig c;
  c.set_lanes_count(3);
  c.set_vehicles_count(50);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  return *SimParams::FromProto(c);
}

// Runs `steps` policy steps with a fixed pseudo-random action schedule and returns everything the
// envs produced (observations, rewards, flags) plus every vehicle's final state.
std::vector<double> Trajectory(const SimParams& p, int num_envs, uint64_t seed, int steps) {
  VecEnv vec(&p, num_envs, seed);
  Rng actions_rng(1234);
  std::vector<float> actions(2 * num_envs), rewards(num_envs);
  std::vector<uint8_t> term(num_envs), trunc(num_envs);
  std::vector<double> out;
  for (int t = 0; t < steps; ++t) {
    for (auto& a : actions) a = static_cast<float>(actions_rng.Uniform(-0.3, 0.6));
    vec.Step(actions.data(), rewards.data(), term.data(), trunc.data());
    for (int i = 0; i < num_envs * kObsSize; ++i) out.push_back(vec.observations()[i]);
    for (int i = 0; i < num_envs; ++i) {
      out.push_back(rewards[i]);
      out.push_back(term[i]);
      out.push_back(trunc[i]);
    }
  }
  for (int i = 0; i < num_envs; ++i) {
    for (const Vehicle& v : vec.env(i).traffic().vehicles()) {
      out.insert(out.end(), {v.x_m, v.y_m, v.heading_rad, v.speed_mps});
    }
  }
  return out;
}

bool BitIdentical(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

TEST(VecEnv, SameSeedGivesABitIdenticalThousandStepTrajectory) {
  const SimParams p = Preset();
  const auto a = Trajectory(p, 1, 5, 1000);
  const auto b = Trajectory(p, 1, 5, 1000);
  EXPECT_TRUE(BitIdentical(a, b));
  EXPECT_FALSE(BitIdentical(a, Trajectory(p, 1, 6, 1000)));
}

TEST(VecEnv, SixtyFourCopiesAreDeterministicAndCopyIUsesSeedPlusI) {
  const SimParams p = Preset();
  const int kSteps = 1000;
  VecEnv a(&p, 64, 100), b(&p, 64, 100);
  std::vector<float> actions(128, 0.1f), rewards(64);
  std::vector<uint8_t> term(64), trunc(64);
  std::vector<float> ra(64), rb(64);
  int resets = 0;
  for (int t = 0; t < kSteps; ++t) {
    a.Step(actions.data(), ra.data(), term.data(), trunc.data());
    resets += static_cast<int>(a.finished().size());
    b.Step(actions.data(), rb.data(), term.data(), trunc.data());
    ASSERT_EQ(std::memcmp(a.observations(), b.observations(), 64 * kObsSize * sizeof(float)), 0);
    ASSERT_EQ(std::memcmp(ra.data(), rb.data(), 64 * sizeof(float)), 0);
  }
  EXPECT_GT(resets, 64);  // auto-reset happened (episodes are 200 steps)
  // Copy i is the same environment as a stand-alone HighwayEnv seeded with 100 + i.
  for (int i : {0, 17, 63}) {
    HighwayEnv single(&p);
    single.Reset(100 + i);
    for (int t = 0; t < kSteps; ++t) {
      const StepResult r = single.Step({double{0.1f}, double{0.1f}});  // VecEnv takes floats
      if (r.terminated || r.truncated) single.ResetNext();
    }
    const auto& va = a.env(i).traffic().vehicles();
    const auto& vs = single.traffic().vehicles();
    ASSERT_EQ(va.size(), vs.size());
    for (size_t k = 0; k < va.size(); ++k) {
      EXPECT_EQ(va[k].x_m, vs[k].x_m);
      EXPECT_EQ(va[k].y_m, vs[k].y_m);
    }
  }
}

TEST(VecEnv, AutoResetKeepsTheFinalObservationAndStatistics) {
  proto::SimConfig c;
  c.set_lanes_count(3);
  c.set_vehicles_count(10);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  c.set_duration_s(1);  // 5 policy steps
  const SimParams p = *SimParams::FromProto(c);
  VecEnv vec(&p, 3, 0);
  std::vector<float> actions(6, 0.0f), rewards(3);
  std::vector<uint8_t> term(3), trunc(3);
  for (int t = 0; t < 4; ++t) {
    vec.Step(actions.data(), rewards.data(), term.data(), trunc.data());
    EXPECT_TRUE(vec.finished().empty());
  }
  float before[kObsSize];
  vec.env(1).Observe(before);
  vec.Step(actions.data(), rewards.data(), term.data(), trunc.data());
  ASSERT_EQ(vec.finished().size(), 3u);
  EXPECT_EQ(trunc[0], 1);
  EXPECT_EQ(vec.finished()[1].env, 1);
  EXPECT_EQ(vec.finished()[1].stats.length, 5);
  // The new episode starts over: the ego is back near x = 200, its observation differs from the
  // final one kept for bootstrapping.
  EXPECT_LT(vec.env(1).ego().x_m, 210);
  EXPECT_EQ(vec.env(1).stats().length, 0);
  EXPECT_NE(std::memcmp(vec.final_observations() + kObsSize, vec.observations() + kObsSize,
                        kObsSize * sizeof(float)),
            0);
  float current[kObsSize];
  vec.env(1).Observe(current);
  EXPECT_EQ(std::memcmp(current, vec.observations() + kObsSize, sizeof(current)), 0);
}

}  // namespace
}  // namespace avdrl::sim
