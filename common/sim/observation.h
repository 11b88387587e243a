// The paper's 7 x 5 lane-slot observation and the time to collision with the leader.
//
// Rows (slots): ego, leader, follower, left leader, left follower, right leader, right follower,
// where "left" is lane index - 1 (highway-env's LANE_LEFT) and each leader/follower pair comes from
// the same neighbour search that IDM uses (Road.neighbour_vehicles). Columns: presence, x, y, vx,
// vy. The ego row is absolute, the others relative to the ego, all normalised with highway-env's
// KinematicObservation ranges and clipped to [-1, 1]; a slot with no lane (road edge) or no vehicle
// within the perception distance is a row of zeros.
#ifndef AVDRL_COMMON_SIM_OBSERVATION_H_
#define AVDRL_COMMON_SIM_OBSERVATION_H_

#include <array>

#include "common/sim/params.h"
#include "common/sim/shapes.h"
#include "common/sim/traffic.h"

namespace avdrl::sim {


enum Slot : int {
  kSlotEgo = 0,
  kSlotLeader = 1,
  kSlotFollower = 2,
  kSlotLeftLeader = 3,
  kSlotLeftFollower = 4,
  kSlotRightLeader = 5,
  kSlotRightFollower = 6,
};
inline constexpr const char* kSlotNames[kObsRows] = {
    "ego", "leader", "follower", "left_leader", "left_follower", "right_leader", "right_follower"};

enum ObsColumn : int { kColPresence = 0, kColX = 1, kColY = 2, kColVx = 3, kColVy = 4 };

// The vehicle index in each slot (kNoVehicle when empty), slot 0 being `ego`.
using SlotVehicles = std::array<int, kObsRows>;
SlotVehicles FindSlots(const SimParams& params, const Traffic& traffic, int ego);

// Writes the 35 floats of the observation, row-major (7 x 5), into `out`.
void Observe(const SimParams& params, const Traffic& traffic, int ego, float* out);
// Same, with the slots already found.
void ObserveSlots(const SimParams& params, const Traffic& traffic, const SlotVehicles& slots,
                  float* out);

// Bumper-to-bumper gap to the same-lane leader (m): centre distance minus the half lengths.
// +infinity when there is no leader.
double LeaderGap(const SimParams& params, const Traffic& traffic, int ego, int leader);

// Time to collision with the same-lane leader (s): the bumper-to-bumper gap over the closing speed
// (ego.velocity - leader.velocity) . ego.direction; +infinity when there is no leader or the gap is
// not closing. A leader already overlapping while closing gives a negative value.
double LeaderTtc(const SimParams& params, const Traffic& traffic, int ego, int leader);

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_OBSERVATION_H_
