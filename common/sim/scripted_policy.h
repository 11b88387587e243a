// Scripted ego policies for rollouts, benchmarks and tests (no learning involved).
#ifndef AVDRL_COMMON_SIM_SCRIPTED_POLICY_H_
#define AVDRL_COMMON_SIM_SCRIPTED_POLICY_H_

#include "common/sim/env.h"
#include "common/util/rng.h"

namespace avdrl::sim {

// Drives the ego like an NPC without lane changes: IDM throttle toward `target_speed_mps` behind
// the leader, and highway-env's lane-keeping steering toward the ego's lane, both scaled into
// [-1, 1] by the ego's action ranges.
EgoAction IdmEgoAction(const HighwayEnv& env, double target_speed_mps);

// Uniform in [-1, 1]^2.
inline EgoAction RandomEgoAction(Rng* rng) {
  return {rng->Uniform(-1, 1), rng->Uniform(-1, 1)};
}

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_SCRIPTED_POLICY_H_
