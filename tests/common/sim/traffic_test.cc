// The traffic model against highway-env's golden values (docs/simulator.md section 16) and its quirks, one test per quirk
// (docs/simulator.md sections 2-8; golden values in section 16).
#include "common/sim/traffic.h"

#include <cmath>

#include "common/sim/pymath.h"
#include "gtest/gtest.h"
#include "test_scene.h"

namespace avdrl::sim {
namespace {

using testing::Ego;
using testing::MakeScene;
using testing::PaperParams;
using testing::V;

TEST(Bicycle, MatchesHighwayEnvGoldenValues) {
  const SimParams p = PaperParams();
  Vehicle v;
  v.kind = VehicleKind::kEgo;
  v.x_m = 100;
  v.y_m = 4;
  v.speed_mps = 20;
  v.accel_mps2 = 1;
  v.steering_rad = 0.1;
  StepVehicle(p, 1.0 / 15, &v);
  EXPECT_NEAR(v.x_m, 101.3316586527, 1e-9);
  EXPECT_NEAR(v.y_m, 4.0668057671, 1e-9);
  EXPECT_NEAR(v.heading_rad, 0.026722306849, 1e-11);
  EXPECT_NEAR(v.speed_mps, 20.066666666667, 1e-11);
  for (int k = 1; k < 15; ++k) StepVehicle(p, 1.0 / 15, &v);
  EXPECT_NEAR(v.x_m, 119.7345575548, 1e-9);
  EXPECT_NEAR(v.y_m, 8.8616723624, 1e-9);
  EXPECT_NEAR(v.heading_rad, 0.410187410136, 1e-11);
  EXPECT_NEAR(v.speed_mps, 21.0, 1e-11);
  EXPECT_EQ(ClosestLane(p, v.x_m, v.y_m, v.heading_rad), 2);
}

TEST(Bicycle, IsExplicitEulerUsingTheOldSpeedAndHeading) {
  const SimParams p = PaperParams();
  Vehicle v;
  v.kind = VehicleKind::kEgo;
  v.speed_mps = 10;
  v.accel_mps2 = 3;
  v.steering_rad = 0.2;
  StepVehicle(p, 0.5, &v);
  const double beta = std::atan(0.5 * std::tan(0.2));
  EXPECT_DOUBLE_EQ(v.x_m, 10 * std::cos(beta) * 0.5);  // old heading 0, old speed 10
  EXPECT_DOUBLE_EQ(v.heading_rad, 10 * std::sin(beta) / 2.5 * 0.5);
  EXPECT_DOUBLE_EQ(v.speed_mps, 11.5);
}

TEST(Bicycle, ClipsTheStoredAccelerationInPlaceAboveMaxSpeed) {
  // clip_actions writes the clipped value back into the action dict, so it stays clipped for the
  // rest of the policy step even once the speed is back below the limit.
  const SimParams p = PaperParams();
  Vehicle v;
  v.kind = VehicleKind::kEgo;
  v.speed_mps = 41;
  v.accel_mps2 = 5;
  StepVehicle(p, 1.0 / 15, &v);
  EXPECT_DOUBLE_EQ(v.accel_mps2, -1.0);
  EXPECT_DOUBLE_EQ(v.speed_mps, 41 - 1.0 / 15);
  StepVehicle(p, 1.0 / 15, &v);  // speed 40.93: min(-1, 40 - 40.93) keeps -1
  EXPECT_DOUBLE_EQ(v.accel_mps2, -1.0);
}

TEST(Bicycle, SpeedIsNotFlooredAtZero) {
  const SimParams p = PaperParams();
  Vehicle v;
  v.kind = VehicleKind::kEgo;
  v.speed_mps = 0.1;
  v.accel_mps2 = -5;
  StepVehicle(p, 1.0 / 15, &v);
  EXPECT_LT(v.speed_mps, 0);
}

TEST(Bicycle, CrashedVehicleBrakesExponentiallyWithZeroSteering) {
  const SimParams p = PaperParams();
  Vehicle v;
  v.kind = VehicleKind::kEgo;
  v.speed_mps = 20;
  v.crashed = true;
  v.accel_mps2 = 5;
  v.steering_rad = 0.3;
  StepVehicle(p, 1.0 / 15, &v);
  EXPECT_EQ(v.steering_rad, 0);
  EXPECT_EQ(v.accel_mps2, -20);
  EXPECT_DOUBLE_EQ(v.speed_mps, 20 - 20.0 / 15);
  EXPECT_EQ(v.heading_rad, 0);
}

TEST(Bicycle, IdmTimerAdvancesEveryStep) {
  const SimParams p = PaperParams();
  Vehicle v;
  v.kind = VehicleKind::kIdm;
  v.timer_s = 0;
  for (int k = 0; k < 15; ++k) StepVehicle(p, 1.0 / 15, &v);
  // Sequential float64 accumulation: 15 x (1/15) falls just short of 1, so do_every (1 < timer)
  // fires one sub-step later.
  EXPECT_EQ(v.timer_s, 0.9999999999999999);
  StepVehicle(p, 1.0 / 15, &v);
  EXPECT_GT(v.timer_s, 1.0);
}

TEST(Idm, MatchesGoldenDesiredGapAndAcceleration) {
  const SimParams p = PaperParams();
  Traffic t = MakeScene(p, {V{0, 0, 25, VehicleKind::kIdm, 0, -1, 28}, V{30, 0, 20}});
  t.mutable_vehicles()[0].idm_delta = 4;
  EXPECT_NEAR(t.DesiredGap(p, 0, 1), 63.637430609198, 1e-9);
  EXPECT_NEAR(t.IdmAcceleration(p, 0, 0, 1), -12.405629483683, 1e-9);
  EXPECT_NEAR(t.IdmAcceleration(p, 0, 0, kNoVehicle), 1.093445764786, 1e-9);
  t.mutable_vehicles()[0].idm_delta = 3.7;
  EXPECT_NEAR(t.IdmAcceleration(p, 0, 0, 1), -12.471564161657, 1e-9);
  // The exponent is the caller's: vehicle 1 predicting vehicle 0 uses vehicle 1's delta.
  t.mutable_vehicles()[1].idm_delta = 4;
  EXPECT_NEAR(t.IdmAcceleration(p, 1, 0, 1), -12.405629483683, 1e-9);
  EXPECT_EQ(t.IdmAcceleration(p, 0, kNoVehicle, 1), 0);
}

TEST(Idm, SquaresTheSignedDesiredGapSoANegativeGapStillBrakes) {
  const SimParams p = PaperParams();
  // A slow follower close behind a fast leader: d* = 10 + 1.5 v + v dv / (2 sqrt(ab)) < 0.
  Traffic t = MakeScene(p, {V{0, 0, 5}, V{12, 0, 40}});
  const double d_star = t.DesiredGap(p, 0, 1);
  ASSERT_LT(d_star, 0);
  const double free = t.IdmAcceleration(p, 0, 0, kNoVehicle);
  const double with_front = t.IdmAcceleration(p, 0, 0, 1);
  EXPECT_NEAR(free - with_front, 3 * (d_star / 12) * (d_star / 12), 1e-12);
  EXPECT_LT(with_front, free);  // no max(0, d*): braking even though the leader pulls away
}

TEST(Idm, PlainEgoHasZeroTargetSpeed) {
  const SimParams p = PaperParams();
  // Evaluated for the ego (as an NPC does in MOBIL), v0 = 0 -> not_zero -> 0.01: a huge braking.
  Traffic t = MakeScene(p, {Ego(0, 0, 25), V{1000, 4, 25}});
  const double a = t.IdmAcceleration(p, 1, 0, kNoVehicle);
  EXPECT_NEAR(a, 3 * (1 - std::pow(25 / 0.01, 4.0)), 1.0);
  EXPECT_LT(a, -1e13);
}

TEST(Steering, MatchesGoldenValues) {
  const SimParams p = PaperParams();
  Vehicle v;
  v.x_m = 50;
  v.y_m = 5;
  v.speed_mps = 25;
  EXPECT_NEAR(SteeringControl(p, v, 1), -0.066654412270, 1e-12);
  EXPECT_NEAR(SteeringControl(p, v, 2), 0.199688976872, 1e-12);
  EXPECT_EQ(ClosestLane(p, 50, 5, 0), 1);
}

TEST(Steering, ClipsToMaxNpcSteeringAtLowSpeed) {
  const SimParams p = PaperParams();
  Vehicle v;
  v.y_m = 0;
  v.heading_rad = -1.0;
  v.speed_mps = 0.001;  // not_zero -> 0.01: the slip command saturates
  EXPECT_DOUBLE_EQ(SteeringControl(p, v, 2), p.max_npc_steering_rad);
}

TEST(Sat, MatchesGoldenCase) {
  const SimParams p = PaperParams();
  Vehicle a, b;
  a.speed_mps = 25;
  b.x_m = 5.2;
  b.y_m = 0.3;
  b.heading_rad = 0.05;
  b.cos_h = std::cos(0.05);
  b.sin_h = std::sin(0.05);
  b.speed_mps = 20;
  const SatResult r = PolygonsIntersecting(p, a, b, 1.0 / 15);
  EXPECT_FALSE(r.intersecting);
  EXPECT_TRUE(r.will_intersect);
  EXPECT_NEAR(r.translation_x, -0.1693981809, 1e-10);
  EXPECT_NEAR(r.translation_y, -0.0084769744, 1e-10);
}

TEST(Sat, TouchingCountsAsIntersecting) {
  const SimParams p = PaperParams();
  Vehicle a, b;
  b.x_m = 5.0;  // rear bumper of b exactly on the front bumper of a: interval distance 0
  EXPECT_TRUE(PolygonsIntersecting(p, a, b, 1.0 / 15).intersecting);
  b.x_m = 5.0001;
  EXPECT_FALSE(PolygonsIntersecting(p, a, b, 1.0 / 15).intersecting);
}

TEST(Lanes, ClosestLaneTiesGoToTheLowerIndex) {
  const SimParams p = PaperParams();
  EXPECT_EQ(ClosestLane(p, 100, 2.0, 0), 0);  // boundary between lanes 0 and 1
  EXPECT_EQ(ClosestLane(p, 100, 2.0000001, 0), 1);
  EXPECT_EQ(ClosestLane(p, 100, 6.0, 0), 1);
  EXPECT_EQ(ClosestLane(p, 100, -7, 0), 0);
  EXPECT_EQ(ClosestLane(p, 100, 30, 0), 2);
  EXPECT_EQ(ClosestLane(p, 100, 9.0, 2.5), 2);  // the heading term is the same for every lane
}

TEST(Lanes, OnRoadBoundariesMatchHighwayEnv) {
  const SimParams p = PaperParams();
  auto on_road = [&](double y) {
    Vehicle v;
    v.x_m = 100;
    v.y_m = y;
    v.lane = ClosestLane(p, v.x_m, v.y_m, 0);
    return OnRoad(p, v);
  };
  EXPECT_FALSE(on_road(-2.01));
  EXPECT_TRUE(on_road(-1.99));
  EXPECT_TRUE(on_road(-2.0));  // |r| <= width / 2 is inclusive
  EXPECT_TRUE(on_road(9.99));
  EXPECT_FALSE(on_road(10.01));
  EXPECT_TRUE(OnLane(p, 0, -5, 0, 0));          // -5 <= s
  EXPECT_FALSE(OnLane(p, 0, -5.001, 0, 0));
  EXPECT_FALSE(OnLane(p, 0, 10005, 0, 0));      // s < length + 5 is strict
}

TEST(Neighbours, VehicleMidLaneChangeIsSeenInTwoLanes) {
  const SimParams p = PaperParams();
  // Checked in highway-env: y = 6.9 counts for lane 1 (y = 4) and lane 2; y = 7.1 only for lane 2.
  Traffic t = MakeScene(p, {Ego(0, 4, 25), V{50, 6.9, 25}, V{0, 8, 25}, V{60, 7.1, 25}});
  EXPECT_EQ(t.NeighbourVehicles(0, 1).front, 1);
  EXPECT_EQ(t.NeighbourVehicles(2, 2).front, 1);
  Traffic u = MakeScene(p, {Ego(0, 4, 25), V{50, 7.1, 25}});
  EXPECT_EQ(u.NeighbourVehicles(0, 1).front, kNoVehicle);
  EXPECT_EQ(u.NeighbourVehicles(0, 2).front, 1);
  EXPECT_EQ(t.lane_membership_size(), 5);  // vehicle 1 is a member of two lanes
}

TEST(Neighbours, HasNoDistanceLimit) {
  const SimParams p = PaperParams();
  Traffic t = MakeScene(p, {Ego(100, 0, 25), V{5100, 0, 25}, V{-4.9, 0, 25}});
  EXPECT_EQ(t.NeighbourVehicles(0, 0).front, 1);
  EXPECT_EQ(t.NeighbourVehicles(0, 0).rear, 2);
}

TEST(Neighbours, TieBreaksFollowTheComparisons) {
  const SimParams p = PaperParams();
  // Front: s <= s_v and s_v <= s_front (non-strict): among equal s the later vehicle wins, and a
  // vehicle level with the ego counts as in front. Rear: s_v < s and s_v > s_rear (strict): among
  // equal s the earlier vehicle wins.
  Traffic t = MakeScene(p, {Ego(100, 4, 25), V{120, 4, 25}, V{120, 3.5, 25}, V{80, 4, 25},
                            V{80, 4.5, 25}, V{100, 5, 25}});
  EXPECT_EQ(t.NeighbourVehicles(0, 1).front, 5);  // level with the ego: s_v = s
  Traffic u = MakeScene(p, {Ego(100, 4, 25), V{120, 4, 25}, V{120, 3.5, 25}, V{80, 4, 25},
                            V{80, 4.5, 25}});
  EXPECT_EQ(u.NeighbourVehicles(0, 1).front, 2);
  EXPECT_EQ(u.NeighbourVehicles(0, 1).rear, 3);
}

TEST(Neighbours, SkipsTheVehicleItselfAndOffLaneVehicles) {
  const SimParams p = PaperParams();
  Traffic t = MakeScene(p, {Ego(100, 0, 25), V{110, 8, 25}, V{-20, 0, 25}});
  EXPECT_EQ(t.NeighbourVehicles(0, 0).front, kNoVehicle);
  EXPECT_EQ(t.NeighbourVehicles(0, 0).rear, kNoVehicle);  // s_v = -20 is off the lane (< -5)
  EXPECT_EQ(t.NeighbourVehicles(1, 2).rear, kNoVehicle);
}

// A scene where vehicle 1 (lane 1) sits behind a slow leader and lane 0 is free ahead.
Traffic BlockedScene(const SimParams& p, VehicleKind rear_kind, double rear_x) {
  Traffic t = MakeScene(p, {V{rear_x, 0, 25, rear_kind},
                            V{1000, 4, 25, VehicleKind::kIdm, 0, -1, 25, 1.5}, V{1015, 4, 15}});
  if (rear_kind == VehicleKind::kIdm) t.mutable_vehicles()[0].target_speed_mps = 25;
  return t;
}

TEST(Mobil, NpcNeverCutsInFrontOfThePlainEgo) {
  const SimParams p = PaperParams(2);  // lanes 0 and 1 only: the one candidate is lane 0
  // The ego, 990 m behind in lane 0, is the nearest follower there. Its IDM with v0 = 0 predicts a
  // braking far beyond 2 m/s^2, so MOBIL refuses the change at any distance.
  Traffic with_ego = BlockedScene(p, VehicleKind::kEgo, 10);
  with_ego.Act(p);
  EXPECT_EQ(with_ego.vehicles()[1].target_lane, 1);
  EXPECT_EQ(with_ego.vehicles()[1].timer_s, 0);  // it did decide (timer reset), and stayed
  // The same scene with an IDM vehicle in the ego's place: the change happens.
  Traffic with_npc = BlockedScene(p, VehicleKind::kIdm, 10);
  with_npc.Act(p);
  EXPECT_EQ(with_npc.vehicles()[1].target_lane, 0);
}

TEST(Mobil, RightWinsWhenBothSidesQualifyAndLeftIsTheLowerIndex) {
  const SimParams p = PaperParams(3);
  Traffic both = MakeScene(p, {V{100, 4, 25, VehicleKind::kIdm, 0, -1, 25, 1.5}, V{115, 4, 15}});
  both.Act(p);
  EXPECT_EQ(both.vehicles()[0].target_lane, 2);  // lane + 1 is checked last
  // Block lane 2 with a slow vehicle just ahead: only "left" = lane index - 1 = 0 remains.
  Traffic left = MakeScene(p, {V{100, 4, 25, VehicleKind::kIdm, 0, -1, 25, 1.5}, V{115, 4, 15},
                               V{110, 8, 15}});
  left.Act(p);
  EXPECT_EQ(left.vehicles()[0].target_lane, 0);
}

TEST(Mobil, DecidesOnlyWhenTheTimerStrictlyExceedsTheDelay) {
  const SimParams p = PaperParams(3);
  Traffic t = MakeScene(p, {V{100, 4, 25, VehicleKind::kIdm, 0, -1, 25, 1.0}, V{115, 4, 15}});
  t.Act(p);
  EXPECT_EQ(t.vehicles()[0].target_lane, 1);  // 1.0 < 1.0 is false
  EXPECT_EQ(t.vehicles()[0].timer_s, 1.0);
  t.mutable_vehicles()[0].timer_s = std::nextafter(1.0, 2.0);
  t.Act(p);
  EXPECT_EQ(t.vehicles()[0].target_lane, 2);
  EXPECT_EQ(t.vehicles()[0].timer_s, 0);
}

TEST(Mobil, NeedsAnAccelerationGainOfAtLeastTheThreshold) {
  const SimParams p = PaperParams(3);
  // No leader at all: nothing to gain by changing lane.
  Traffic t = MakeScene(p, {V{100, 4, 25, VehicleKind::kIdm, 0, -1, 25, 1.5}});
  t.Act(p);
  EXPECT_EQ(t.vehicles()[0].target_lane, 1);
}

TEST(Mobil, StandingVehiclesDoNotChangeLane) {
  const SimParams p = PaperParams(3);
  Traffic t = MakeScene(p, {V{100, 4, 0.5, VehicleKind::kIdm, 0, -1, 25, 1.5}, V{106, 4, 0}});
  t.Act(p);
  EXPECT_EQ(t.vehicles()[0].target_lane, 1);  // |v| < 1
}

TEST(LaneChange, AbortsWhenAnotherControlledVehicleTargetsTheSameLaneJustAhead) {
  const SimParams p = PaperParams(3);
  // Vehicle 0 changes 0 -> 1; vehicle 1, 8 m ahead, changes 2 -> 1: 0 < d < d*, so 0 aborts.
  Traffic t = MakeScene(p, {V{100, 0.5, 25, VehicleKind::kIdm, 0, 1}, V{108, 7.5, 25, VehicleKind::kIdm, 0, 1}});
  t.Act(p);
  EXPECT_EQ(t.vehicles()[0].target_lane, 0);
  EXPECT_EQ(t.vehicles()[1].target_lane, 1);  // vehicle 0 (now targeting 0) no longer conflicts
  // Behind (d < 0): no abort.
  Traffic u = MakeScene(p, {V{108, 0.5, 25, VehicleKind::kIdm, 0, 1}, V{100, 7.5, 25, VehicleKind::kIdm, 0, 1}});
  u.Act(p);
  EXPECT_EQ(u.vehicles()[0].target_lane, 1);
  // The plain ego is not a ControlledVehicle: it never causes an abort.
  Traffic w = MakeScene(p, {V{100, 0.5, 25, VehicleKind::kIdm, 0, 1}, Ego(108, 7.5, 25)});
  w.Act(p);
  EXPECT_EQ(w.vehicles()[0].target_lane, 1);
}

TEST(LaneChange, UsesTheMinimumOfCurrentAndTargetLaneIdm) {
  const SimParams p = PaperParams(3);
  // Changing 1 -> 2 with a slow vehicle close ahead in lane 2: the target lane's IDM dominates.
  Traffic t = MakeScene(p, {V{100, 4, 25, VehicleKind::kIdm, 0, 2}, V{112, 8, 10}});
  t.Act(p);
  EXPECT_DOUBLE_EQ(t.vehicles()[0].accel_mps2,
                   std::max(-6.0, t.IdmAcceleration(p, 0, 0, 1)));
  EXPECT_LT(t.vehicles()[0].accel_mps2, 0);
}

TEST(Collisions, APredictedOverlapPushesApartAndCrashesOnTheNextStep) {
  const SimParams p = PaperParams(3);
  const double dt = p.dt_s;
  // After one step the gap is 0.3 m while the relative displacement per step is 0.67 m: the one-step
  // prediction fires (impact), but the rectangles do not overlap yet (no crash).
  Traffic t = MakeScene(p, {Ego(0, 0, 30), V{5.0 + 0.3 + (30 - 20) * dt, 0, 20}});
  t.mutable_vehicles()[1].enable_lane_change = false;
  t.Step(p, dt);
  EXPECT_FALSE(t.vehicles()[0].crashed);
  EXPECT_FALSE(t.vehicles()[1].crashed);
  EXPECT_TRUE(t.vehicles()[0].has_impact);
  EXPECT_LT(t.vehicles()[0].impact_x_m, 0);
  EXPECT_DOUBLE_EQ(t.vehicles()[0].impact_x_m, -t.vehicles()[1].impact_x_m);
  t.Step(p, dt);
  EXPECT_TRUE(t.vehicles()[0].crashed);
  EXPECT_TRUE(t.vehicles()[1].crashed);
}

TEST(Collisions, NpcPairsAreSkippedWhenNpcCollisionsAreOff) {
  proto::SimConfig c;
  c.set_lanes_count(3);
  c.set_npc_collisions(false);
  const SimParams p = *SimParams::FromProto(c);
  Traffic t = MakeScene(p, {Ego(0, 8, 25), V{100, 0, 25}, V{102, 0, 25}, V{3, 8, 25}});
  t.Step(p, p.dt_s);
  EXPECT_FALSE(t.vehicles()[1].crashed);
  EXPECT_FALSE(t.vehicles()[2].crashed);
  EXPECT_TRUE(t.vehicles()[0].crashed);  // ego-NPC pairs are still checked
  EXPECT_TRUE(t.vehicles()[3].crashed);
}

TEST(Collisions, CrashedNpcStopsDecidingAndKeepsItsAction) {
  const SimParams p = PaperParams(3);
  Traffic t = MakeScene(p, {V{100, 4, 20, VehicleKind::kIdm, 0, -1, 25, 1.5}, V{115, 4, 10}});
  Vehicle& v = t.mutable_vehicles()[0];
  v.crashed = true;
  v.steering_rad = 0.1;
  v.accel_mps2 = 2;
  t.Act(p);
  EXPECT_EQ(t.vehicles()[0].target_lane, 1);
  EXPECT_EQ(t.vehicles()[0].steering_rad, 0.1);
  EXPECT_EQ(t.vehicles()[0].timer_s, 1.5);
}

}  // namespace
}  // namespace avdrl::sim
