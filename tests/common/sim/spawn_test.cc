// Random spawning: the seed-independent parts of highway-env's create_random (docs/simulator.md section 9).
#include "common/sim/spawn.h"

#include <algorithm>
#include <cmath>

#include "gtest/gtest.h"
#include "test_scene.h"

namespace avdrl::sim {
namespace {

using testing::PaperParams;

SimParams PresetParams(int lanes = 3) {
  proto::SimConfig c;
  c.set_lanes_count(lanes);
  c.set_vehicles_count(50);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  return *SimParams::FromProto(c);
}

TEST(Spawn, OffsetUsesTheLaneCountDecay) {
  EXPECT_NEAR(SpawnOffset(PaperParams(3), 1.0, 0.0) / 12.0, 0.687289279, 1e-9);
  EXPECT_NEAR(SpawnOffset(PaperParams(4), 1.0, 0.0) / 12.0, 0.606530660, 1e-9);
  EXPECT_NEAR(SpawnOffset(PaperParams(3), 2.0, 25.0), 2 * 37 * 0.687289279, 1e-7);
}

TEST(Spawn, InitialTimerIsPositionTimesPiModOne) {
  EXPECT_EQ(InitialLaneChangeTimer(PaperParams(), 130, 0), 0.40704496667308376);
}

TEST(Spawn, EgoComesFirstAndIsTheRearMostVehicle) {
  const SimParams p = PresetParams();
  for (uint64_t seed = 0; seed < 200; ++seed) {
    Rng rng(seed);
    Traffic t;
    SpawnHighway(p, &rng, &t);
    ASSERT_EQ(t.size(), 51);
    const Vehicle& ego = t.vehicles()[0];
    EXPECT_EQ(ego.kind, VehicleKind::kEgo);
    // 3 lanes, ego_spacing 2, speed 25: x in [198.35, 208.52].
    EXPECT_GE(ego.x_m, 198.35);
    EXPECT_LE(ego.x_m, 208.52);
    EXPECT_EQ(ego.speed_mps, 25);
    EXPECT_EQ(ego.heading_rad, 0);
    EXPECT_EQ(ego.y_m, 4.0 * ego.lane);
    for (int i = 1; i < t.size(); ++i) EXPECT_GT(t.vehicles()[i].x_m, ego.x_m);
  }
}

TEST(Spawn, EachNpcIsPlacedAheadOfTheFrontMostOne) {
  const SimParams p = PresetParams();
  Rng rng(7);
  Traffic t;
  SpawnHighway(p, &rng, &t);
  double front = t.vehicles()[0].x_m;
  for (int i = 1; i < t.size(); ++i) {
    const Vehicle& v = t.vehicles()[i];
    EXPECT_EQ(v.kind, VehicleKind::kIdm);
    EXPECT_GE(v.speed_mps, 21.0);  // U(0.7, 0.8) x speed limit 30
    EXPECT_LT(v.speed_mps, 24.0);
    EXPECT_EQ(v.target_speed_mps, v.speed_mps);
    EXPECT_GE(v.idm_delta, 3.5);
    EXPECT_LT(v.idm_delta, 4.5);
    EXPECT_EQ(v.y_m, 4.0 * v.lane);
    EXPECT_EQ(v.target_lane, v.lane);
    EXPECT_EQ(v.timer_s, InitialLaneChangeTimer(p, v.x_m, v.y_m));
    const double offset = SpawnOffset(p, 1.0, v.speed_mps);
    EXPECT_GE(v.x_m - front, 0.9 * offset - 1e-9);
    EXPECT_LE(v.x_m - front, 1.1 * offset + 1e-9);
    // Offsets between 22.7 and 24.7 m for speeds in [21, 24] on 3 lanes.
    EXPECT_GT(offset, 22.68);
    EXPECT_LT(offset, 24.75);
    front = v.x_m;
  }
}

TEST(Spawn, LanesAreUniformAndInitialLaneIsRespected) {
  const SimParams p = PresetParams();
  int counts[3] = {0, 0, 0};
  for (uint64_t seed = 0; seed < 100; ++seed) {
    Rng rng(seed);
    Traffic t;
    SpawnHighway(p, &rng, &t);
    for (const Vehicle& v : t.vehicles()) ++counts[v.lane];
  }
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(counts[k] / 5100.0, 1.0 / 3, 0.03);
  proto::SimConfig c;
  c.set_lanes_count(3);
  c.set_initial_lane_id(2);
  const SimParams q = *SimParams::FromProto(c);
  Rng rng(3);
  Traffic t;
  SpawnHighway(q, &rng, &t);
  EXPECT_EQ(t.vehicles()[0].lane, 2);
}

TEST(Spawn, IsDeterministicPerSeed) {
  const SimParams p = PresetParams();
  Rng a(11), b(11), c(12);
  Traffic ta, tb, tc;
  SpawnHighway(p, &a, &ta);
  SpawnHighway(p, &b, &tb);
  SpawnHighway(p, &c, &tc);
  bool differs = false;
  for (int i = 0; i < ta.size(); ++i) {
    EXPECT_EQ(ta.vehicles()[i].x_m, tb.vehicles()[i].x_m);
    EXPECT_EQ(ta.vehicles()[i].idm_delta, tb.vehicles()[i].idm_delta);
    differs |= ta.vehicles()[i].x_m != tc.vehicles()[i].x_m;
  }
  EXPECT_TRUE(differs);
}

}  // namespace
}  // namespace avdrl::sim
