// The one home of the observation's and the action's shapes: every model, rollout batch, chunk
// check and learner option takes them from here (header only, no dependencies).
//
// Observation: 7 lane slots x 5 features, row-major (common/sim/observation.h says what they are).
// Action: (throttle, steering) in [-1, 1] (common/sim/env.h maps them to acceleration and steering).
#ifndef AVDRL_COMMON_SIM_SHAPES_H_
#define AVDRL_COMMON_SIM_SHAPES_H_

namespace avdrl::sim {

inline constexpr int kObsRows = 7;
inline constexpr int kObsCols = 5;
inline constexpr int kObsSize = kObsRows * kObsCols;
inline constexpr int kActionDim = 2;

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_SHAPES_H_
