// Branching an episode and the interventions on one vehicle (common/sim/intervention.h).
#include "common/sim/intervention.h"

#include <cstring>

#include "common/sim/observation.h"
#include "common/sim/scripted_policy.h"
#include "gtest/gtest.h"
#include "test_scene.h"

namespace avdrl::sim {
namespace {

using testing::Ego;
using testing::MakeScene;
using testing::PaperParams;
using testing::V;

SimParams Paper(int vehicles = 50) {
  proto::SimConfig c;
  c.set_lanes_count(3);
  c.set_vehicles_count(vehicles);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  c.set_duration_s(40);
  return *SimParams::FromProto(c);
}

// Every field of every vehicle, bit for bit.
void ExpectSameScene(const Traffic& a, const Traffic& b, int step) {
  ASSERT_EQ(a.size(), b.size()) << "step " << step;
  for (int i = 0; i < a.size(); ++i) {
    const Vehicle& u = a.vehicles()[i];
    const Vehicle& v = b.vehicles()[i];
    const double du[] = {u.x_m, u.y_m, u.heading_rad, u.speed_mps, u.steering_rad, u.accel_mps2,
                         u.impact_x_m, u.impact_y_m, u.target_speed_mps, u.idm_delta, u.timer_s,
                         u.cos_h, u.sin_h};
    const double dv[] = {v.x_m, v.y_m, v.heading_rad, v.speed_mps, v.steering_rad, v.accel_mps2,
                         v.impact_x_m, v.impact_y_m, v.target_speed_mps, v.idm_delta, v.timer_s,
                         v.cos_h, v.sin_h};
    EXPECT_EQ(std::memcmp(du, dv, sizeof du), 0) << "vehicle " << i << " at step " << step;
    EXPECT_EQ(u.lane, v.lane);
    EXPECT_EQ(u.target_lane, v.target_lane);
    EXPECT_EQ(u.crashed, v.crashed);
    EXPECT_EQ(u.kind, v.kind);
  }
}

// A deterministic ego that changes lanes now and then, so the branch sees lane changes too.
EgoAction Driver(const HighwayEnv& env, int t) {
  EgoAction a = IdmEgoAction(env, 25);
  if (t % 40 >= 30) a.steering = t % 80 < 40 ? 0.05 : -0.05;
  return a;
}

TEST(Branch, ACopyDrivenAlikeReproducesTheOriginalBitForBit) {
  const SimParams p = Paper();
  for (uint64_t seed : {3u, 11u}) {
    HighwayEnv env(&p);
    env.Reset(seed);
    for (int t = 0; t < 25; ++t) env.Step(Driver(env, t));
    HighwayEnv branch = env;
    ASSERT_TRUE(ApplyIntervention(&branch, 1, InterventionKind::kNone, {}).ok());
    for (int t = 25; t < 200; ++t) {
      const StepResult a = env.Step(Driver(env, t));
      const StepResult b = branch.Step(Driver(branch, t));
      EXPECT_EQ(a.reward, b.reward);
      EXPECT_EQ(a.terminated, b.terminated);
      EXPECT_EQ(a.truncated, b.truncated);
      ExpectSameScene(env.traffic(), branch.traffic(), t);
      if (a.terminated || a.truncated) break;
    }
    EXPECT_EQ(env.stats().episode_return, branch.stats().episode_return);
    EXPECT_EQ(env.time_s(), branch.time_s());
    // The generator is part of the copy: the next episodes are the same too.
    env.ResetNext();
    branch.ResetNext();
    ExpectSameScene(env.traffic(), branch.traffic(), -1);
  }
}

class InterventionTest : public ::testing::Test {
 protected:
  // Lane 1 ego at x=100; a leader 30 m ahead and a follower 30 m behind in its lane; a left leader
  // 20 m ahead in lane 0 (all IDM, 20 m/s, target speed 25 m/s so that IDM accelerates them).
  void SetUp() override {
    env_.ResetTo(MakeScene(p_, {Ego(100, 4, 20), V{130, 4, 20, VehicleKind::kIdm, 0, -1, 25},
                                V{70, 4, 20, VehicleKind::kIdm, 0, -1, 25},
                                V{120, 0, 20, VehicleKind::kIdm, 0, -1, 25}}));
  }
  SimParams p_ = PaperParams(3);
  HighwayEnv env_{&p_};
};

TEST_F(InterventionTest, RemoveTakesTheVehicleOutOfTheSceneAndItsSlot) {
  ASSERT_EQ(FindSlots(p_, env_.traffic(), 0)[kSlotLeader], 1);
  ASSERT_TRUE(ApplyIntervention(&env_, 1, InterventionKind::kRemove, {}).ok());
  EXPECT_EQ(env_.traffic().size(), 3);
  const SlotVehicles slots = FindSlots(p_, env_.traffic(), 0);
  EXPECT_EQ(slots[kSlotLeader], kNoVehicle);
  EXPECT_EQ(env_.traffic().vehicles()[slots[kSlotFollower]].x_m, 70);  // the others keep theirs
  EXPECT_EQ(env_.traffic().vehicles()[slots[kSlotLeftLeader]].x_m, 120);
  env_.Step({});  // the scene steps on without it
  EXPECT_EQ(env_.traffic().size(), 3);
}

TEST_F(InterventionTest, CloserAndFurtherMoveAlongTheRoadRelativeToTheEgo) {
  const InterventionParams params{.shift_m = 10};
  HighwayEnv a = env_, b = env_, c = env_, d = env_;
  ASSERT_TRUE(ApplyIntervention(&a, 1, InterventionKind::kCloser, params).ok());
  ASSERT_TRUE(ApplyIntervention(&b, 1, InterventionKind::kFurther, params).ok());
  ASSERT_TRUE(ApplyIntervention(&c, 2, InterventionKind::kCloser, params).ok());
  ASSERT_TRUE(ApplyIntervention(&d, 2, InterventionKind::kFurther, params).ok());
  EXPECT_EQ(a.traffic().vehicles()[1].x_m, 120);  // the leader, 10 m back toward the ego
  EXPECT_EQ(b.traffic().vehicles()[1].x_m, 140);
  EXPECT_EQ(c.traffic().vehicles()[2].x_m, 80);   // the follower, 10 m forward toward the ego
  EXPECT_EQ(d.traffic().vehicles()[2].x_m, 60);
  // Nothing else changed.
  for (int i : {0, 2, 3}) EXPECT_EQ(a.traffic().vehicles()[i].x_m, env_.traffic().vehicles()[i].x_m);
  EXPECT_EQ(a.traffic().vehicles()[1].speed_mps, 20);
  EXPECT_EQ(a.traffic().vehicles()[1].y_m, 4);
}

TEST_F(InterventionTest, AMoveIntoAnotherVehicleOrPastTheEgoIsInfeasibleAndChangesNothing) {
  const HighwayEnv before = env_;
  // The leader 30 m ahead moved 24.5 m closer: 0.5 m bumper to bumper from the ego.
  absl::Status s = ApplyIntervention(&env_, 1, InterventionKind::kCloser, {.shift_m = 24.5});
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;
  EXPECT_NE(s.message().find("infeasible"), std::string::npos) << s;
  // Moved 40 m closer it would pass the ego.
  s = ApplyIntervention(&env_, 1, InterventionKind::kCloser, {.shift_m = 40});
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;
  // The left leader in another lane may come level-ish, but not past the ego.
  EXPECT_EQ(ApplyIntervention(&env_, 3, InterventionKind::kCloser, {.shift_m = 25}).code(),
            absl::StatusCode::kFailedPrecondition);
  ExpectSameScene(before.traffic(), env_.traffic(), 0);
  // 24 m closer leaves exactly 1 m: allowed.
  EXPECT_TRUE(ApplyIntervention(&env_, 1, InterventionKind::kCloser, {.shift_m = 24}).ok());
}

TEST_F(InterventionTest, SlowerAndFasterSetTheSpeedAndTheTargetSpeed) {
  const InterventionParams params{.speed_delta_mps = 5};
  HighwayEnv a = env_, b = env_;
  ASSERT_TRUE(ApplyIntervention(&a, 1, InterventionKind::kSlower, params).ok());
  ASSERT_TRUE(ApplyIntervention(&b, 1, InterventionKind::kFaster, params).ok());
  EXPECT_EQ(a.traffic().vehicles()[1].speed_mps, 15);
  EXPECT_EQ(a.traffic().vehicles()[1].target_speed_mps, 15);
  EXPECT_EQ(b.traffic().vehicles()[1].speed_mps, 25);
  EXPECT_EQ(b.traffic().vehicles()[1].target_speed_mps, 25);
  HighwayEnv c = env_;
  ASSERT_TRUE(ApplyIntervention(&c, 1, InterventionKind::kSlower, {.speed_delta_mps = 50}).ok());
  EXPECT_EQ(c.traffic().vehicles()[1].speed_mps, 0);  // not below 0
}

TEST_F(InterventionTest, AFrozenVehicleKeepsItsSpeedAndLineWhileItsTwinAccelerates) {
  HighwayEnv frozen = env_;
  frozen.mutable_traffic().mutable_vehicles()[3].heading_rad = 0.05;  // mid lane change
  frozen.mutable_traffic().mutable_vehicles()[3].cos_h = std::cos(0.05);
  frozen.mutable_traffic().mutable_vehicles()[3].sin_h = std::sin(0.05);
  ASSERT_TRUE(ApplyIntervention(&frozen, 3, InterventionKind::kFreeze, {}).ok());
  for (int t = 0; t < 10; ++t) {
    env_.Step({});
    frozen.Step({});
  }
  const Vehicle& f = frozen.traffic().vehicles()[3];
  EXPECT_EQ(f.speed_mps, 20);
  EXPECT_EQ(f.y_m, 0);
  EXPECT_EQ(f.heading_rad, 0);
  EXPECT_NEAR(f.x_m, 120 + 20 * 10 * p_.policy_dt_s, 1e-9);
  EXPECT_GT(env_.traffic().vehicles()[3].speed_mps, 20.5);  // IDM toward its 25 m/s target
}

TEST_F(InterventionTest, BadRequestsAreErrorsNamingTheProblem) {
  EXPECT_EQ(ApplyIntervention(&env_, 0, InterventionKind::kRemove, {}).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ApplyIntervention(&env_, 4, InterventionKind::kRemove, {}).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ApplyIntervention(&env_, -1, InterventionKind::kRemove, {}).code(),
            absl::StatusCode::kInvalidArgument);
  const absl::Status s = ApplyIntervention(&env_, 1, InterventionKind::kCloser, {.shift_m = -3});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("shift_m"), std::string::npos) << s;
  EXPECT_EQ(ApplyIntervention(&env_, 1, InterventionKind::kSlower, {.speed_delta_mps = 0}).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(env_.traffic().size(), 4);
}

TEST(InterventionKind, NamesRoundTripAndUnknownNamesAreListed) {
  for (int k = 0; k < kNumInterventionKinds; ++k) {
    const auto kind = static_cast<InterventionKind>(k);
    auto parsed = ParseInterventionKind(InterventionKindName(kind));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, kind);
  }
  const auto bad = ParseInterventionKind("teleport");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("freeze"), std::string::npos);
}

}  // namespace
}  // namespace avdrl::sim
