// Scenarios: exact initial scenes from a proto::Scenario, for replays and tests.
#ifndef AVDRL_COMMON_SIM_SCENARIO_H_
#define AVDRL_COMMON_SIM_SCENARIO_H_

#include "absl/status/statusor.h"
#include "common/sim/params.h"
#include "common/sim/traffic.h"
#include "proto/sim.pb.h"

namespace avdrl::sim {

// The SimConfig a scenario runs under: scenario.sim, with the scenario's own lanes_count,
// frequencies and npc_collisions taking precedence where set (or where sim leaves them unset).
proto::SimConfig ScenarioSimConfig(const proto::Scenario& scenario);

// Builds the scene. InvalidArgument (naming the vehicle and field) when vehicle 0 is not the ego,
// another vehicle is, a number is not finite, or a target lane does not exist.
absl::StatusOr<Traffic> TrafficFromScenario(const SimParams& params,
                                            const proto::Scenario& scenario);

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_SCENARIO_H_
