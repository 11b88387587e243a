// Interventions on a running episode: the do-operator on one vehicle of the scene.
//
// A HighwayEnv is a copyable value (every vehicle, its IDM/MOBIL timers, the clock, the episode
// statistics and the generator), so a branch is a copy: the copy, stepped with the same actions,
// reproduces the original bit for bit. ApplyIntervention then changes exactly one vehicle (never
// the ego) and nothing else, and the branch drives on. docs/causal.md, "Interventions".
//
// Kinds, relative to the ego:
//   remove   the vehicle leaves the scene (later vehicles move down one index)
//   closer   moved `shift_m` along the road toward the ego (a vehicle ahead back, one behind forward)
//   further  moved `shift_m` away from the ego
//   slower   speed and IDM target speed lowered by `speed_delta_mps` (not below 0)
//   faster   speed and IDM target speed raised by `speed_delta_mps` (not above the max speed)
//   freeze   the vehicle stops deciding: it becomes a plain kinematic vehicle that drives straight
//            along the road (heading 0) at its present speed, with no acceleration, no steering and
//            no lane changes (highway-env's Vehicle with action {0, 0})
// A move that would leave less than `min_gap_m` bumper to bumper to a vehicle beside which it
// would drive (lateral overlap), or put it on the other side of the ego, is infeasible.
#ifndef AVDRL_COMMON_SIM_INTERVENTION_H_
#define AVDRL_COMMON_SIM_INTERVENTION_H_

#include <array>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/sim/env.h"

namespace avdrl::sim {

enum class InterventionKind : int {
  kNone = 0,  // the unmodified branch
  kRemove = 1,
  kCloser = 2,
  kFurther = 3,
  kSlower = 4,
  kFaster = 5,
  kFreeze = 6,
};
inline constexpr int kNumInterventionKinds = 7;
inline constexpr std::array<InterventionKind, kNumInterventionKinds - 1> kAllInterventions = {
    InterventionKind::kRemove, InterventionKind::kCloser, InterventionKind::kFurther,
    InterventionKind::kSlower, InterventionKind::kFaster, InterventionKind::kFreeze};

// "none", "remove", "closer", "further", "slower", "faster", "freeze".
const char* InterventionKindName(InterventionKind kind);
// The inverse; InvalidArgument listing the names otherwise.
absl::StatusOr<InterventionKind> ParseInterventionKind(const std::string& name);

struct InterventionParams {
  double shift_m = 10;          // closer / further, metres along the road (> 0)
  double speed_delta_mps = 5;   // slower / faster (> 0)
  double min_gap_m = 1;         // bumper-to-bumper gap a moved vehicle must keep (>= 0)
};
// InvalidArgument naming the field for a non-finite or out-of-range value.
absl::Status ValidateInterventionParams(const InterventionParams& params);

// Applies `kind` to vehicle `vehicle` of env's scene. InvalidArgument for the ego (index 0) or an
// index outside the scene; FailedPrecondition starting "infeasible:" for a move that breaks the
// rule above. On error the env is unchanged. kNone changes nothing.
absl::Status ApplyIntervention(HighwayEnv* env, int vehicle, InterventionKind kind,
                               const InterventionParams& params);

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_INTERVENTION_H_
