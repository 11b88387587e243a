// Random scene creation: highway-env's Vehicle.create_random / IDMVehicle.randomize_behavior and
// HighwayEnv._create_vehicles (docs/simulator.md section 9).
#ifndef AVDRL_COMMON_SIM_SPAWN_H_
#define AVDRL_COMMON_SIM_SPAWN_H_

#include "common/sim/params.h"
#include "common/util/rng.h"
#include "common/sim/traffic.h"

namespace avdrl::sim {

// The longitudinal spacing unit of create_random: spacing * (12 + speed) * exp(-5/40 * lanes).
double SpawnOffset(const SimParams& params, double spacing, double speed_mps);

// IDMVehicle's initial timer: (x + y) * pi mod LANE_CHANGE_DELAY (floor modulo).
double InitialLaneChangeTimer(const SimParams& params, double x_m, double y_m);

// Creates the ego first (lane initial_lane_id or uniform, speed ego_initial_speed_mps, spacing
// ego_spacing), then vehicles_count IDM vehicles, each placed ahead of the front-most vehicle with
// spacing 1 / vehicles_density. Draws, per vehicle in this order: lane, speed (NPCs), spacing
// factor U(0.9, 1.1), then the IDM exponent (NPCs). Replaces the contents of `traffic`.
void SpawnHighway(const SimParams& params, Rng* rng, Traffic* traffic);

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_SPAWN_H_
