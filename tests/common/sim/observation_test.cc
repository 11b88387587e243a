// The paper's lane-slot observation and TTC on hand-built scenes.
#include "common/sim/observation.h"

#include <cmath>
#include <limits>

#include "common/sim/pymath.h"
#include "gtest/gtest.h"
#include "test_scene.h"

namespace avdrl::sim {
namespace {

using testing::Ego;
using testing::MakeScene;
using testing::PaperParams;
using testing::V;

float Norm(double v, double range) {
  return static_cast<float>(Clip(Lmap(v, -range, range, -1, 1), -1, 1));
}

std::array<float, kObsSize> Obs(const SimParams& p, const Traffic& t) {
  std::array<float, kObsSize> o;
  Observe(p, t, 0, o.data());
  return o;
}

TEST(Observation, FillsEverySlotInItsOrder) {
  const SimParams p = PaperParams();
  // Ego in the middle lane; vehicle i is placed for slot i.
  Traffic t = MakeScene(p, {Ego(300, 4, 25), V{330, 4, 20}, V{280, 4, 27}, V{350, 0, 22},
                            V{260, 0, 24}, V{310, 8, 26}, V{240, 8, 23}});
  const SlotVehicles slots = FindSlots(p, t, 0);
  for (int s = 0; s < kObsRows; ++s) EXPECT_EQ(slots[s], s) << kSlotNames[s];
  const auto o = Obs(p, t);
  // The ego row is absolute: x = 300 normalises beyond 1 and is clipped; y = 4 of +-12.
  EXPECT_EQ(o[0], 1.0f);
  EXPECT_EQ(o[1], 1.0f);
  EXPECT_EQ(o[2], Norm(4, 12));
  EXPECT_FLOAT_EQ(o[2], 1.0f / 3);
  EXPECT_EQ(o[3], Norm(25, 80));
  EXPECT_EQ(o[4], 0.0f);
  for (int s = 1; s < kObsRows; ++s) {
    const Vehicle& v = t.vehicles()[s];
    const float* r = &o[s * kObsCols];
    EXPECT_EQ(r[kColPresence], 1.0f);
    EXPECT_EQ(r[kColX], Norm(v.x_m - 300, 200)) << s;
    EXPECT_EQ(r[kColY], Norm(v.y_m - 4, 12)) << s;
    EXPECT_EQ(r[kColVx], Norm(v.speed_mps - 25, 80)) << s;
    EXPECT_EQ(r[kColVy], 0.0f);
  }
  EXPECT_FLOAT_EQ(o[kSlotLeader * kObsCols + kColX], 30.0f / 200);
  EXPECT_FLOAT_EQ(o[kSlotLeftFollower * kObsCols + kColY], -4.0f / 12);
}

TEST(Observation, RoadEdgesGiveZeroRows) {
  const SimParams p = PaperParams();
  // Ego in lane 0: there is no left lane (index -1).
  Traffic t = MakeScene(p, {Ego(300, 0, 25), V{330, 0, 20}, V{320, 4, 20}, V{280, 4, 20}});
  auto o = Obs(p, t);
  for (int c = 0; c < kObsCols; ++c) {
    EXPECT_EQ(o[kSlotLeftLeader * kObsCols + c], 0.0f);
    EXPECT_EQ(o[kSlotLeftFollower * kObsCols + c], 0.0f);
  }
  EXPECT_EQ(o[kSlotRightLeader * kObsCols], 1.0f);
  EXPECT_EQ(o[kSlotRightFollower * kObsCols], 1.0f);
  EXPECT_EQ(o[kSlotFollower * kObsCols], 0.0f);  // nobody behind in lane 0
  // Ego in the last lane: there is no right lane.
  Traffic u = MakeScene(p, {Ego(300, 8, 25), V{330, 4, 20}, V{280, 4, 20}});
  o = Obs(p, u);
  EXPECT_EQ(o[kSlotLeftLeader * kObsCols], 1.0f);
  EXPECT_EQ(o[kSlotRightLeader * kObsCols], 0.0f);
  EXPECT_EQ(o[kSlotRightFollower * kObsCols], 0.0f);
}

TEST(Observation, VehicleHalfwayThroughALaneChangeIsSeenInTwoLanes) {
  const SimParams p = PaperParams();
  Traffic t = MakeScene(p, {Ego(300, 4, 25), V{320, 6.9, 25}});
  const SlotVehicles slots = FindSlots(p, t, 0);
  EXPECT_EQ(slots[kSlotLeader], 1);
  EXPECT_EQ(slots[kSlotRightLeader], 1);
  EXPECT_EQ(slots[kSlotLeftLeader], kNoVehicle);
}

TEST(Observation, PerceptionRangeIs200Metres) {
  const SimParams p = PaperParams();
  Traffic near = MakeScene(p, {Ego(300, 4, 25), V{499.9, 4, 25}, V{100.5, 4, 25}});
  EXPECT_EQ(FindSlots(p, near, 0)[kSlotLeader], 1);
  EXPECT_EQ(FindSlots(p, near, 0)[kSlotFollower], 2);
  Traffic far = MakeScene(p, {Ego(300, 4, 25), V{500, 4, 25}, V{100, 4, 25}});
  EXPECT_EQ(FindSlots(p, far, 0)[kSlotLeader], kNoVehicle);  // distance < 200 is strict
  EXPECT_EQ(FindSlots(p, far, 0)[kSlotFollower], kNoVehicle);
  const auto o = Obs(p, far);
  for (int c = 0; c < kObsCols; ++c) EXPECT_EQ(o[kSlotLeader * kObsCols + c], 0.0f);
  // The distance is Euclidean: a vehicle 199.99 m ahead one lane over is beyond 200 m.
  Traffic diag = MakeScene(p, {Ego(300, 4, 25), V{499.99, 8, 25}});
  EXPECT_EQ(FindSlots(p, diag, 0)[kSlotRightLeader], kNoVehicle);
}

TEST(Observation, ValuesAreClippedToUnitRange) {
  const SimParams p = PaperParams();
  Traffic t = MakeScene(p, {Ego(300, 4, 40), V{310, 4, -45}});
  const auto o = Obs(p, t);
  EXPECT_EQ(o[kSlotLeader * kObsCols + kColVx], -1.0f);  // -85 m/s of +-80
  for (float v : o) {
    EXPECT_GE(v, -1.0f);
    EXPECT_LE(v, 1.0f);
  }
}

TEST(Ttc, IsBumperGapOverClosingSpeed) {
  const SimParams p = PaperParams();
  Traffic t = MakeScene(p, {Ego(300, 4, 25), V{330, 4, 20}});
  EXPECT_DOUBLE_EQ(LeaderGap(p, t, 0, 1), 25.0);
  EXPECT_DOUBLE_EQ(LeaderTtc(p, t, 0, 1), 25.0 / 5.0);
  Traffic opening = MakeScene(p, {Ego(300, 4, 25), V{330, 4, 25}});
  EXPECT_EQ(LeaderTtc(p, opening, 0, 1), std::numeric_limits<double>::infinity());
  EXPECT_EQ(LeaderTtc(p, t, 0, kNoVehicle), std::numeric_limits<double>::infinity());
  // The closing speed is projected on the ego's direction.
  Traffic turned = MakeScene(p, {Ego(300, 4, 25), V{330, 4, 20}});
  Vehicle& e = turned.mutable_vehicles()[0];
  e.heading_rad = 0.1;
  e.cos_h = std::cos(0.1);
  e.sin_h = std::sin(0.1);
  EXPECT_NEAR(LeaderTtc(p, turned, 0, 1), 25.0 / (25.0 - 20.0 * std::cos(0.1)), 1e-12);
}

}  // namespace
}  // namespace avdrl::sim
