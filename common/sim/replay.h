// Replaying an exact scenario under a given ego action sequence, in the fixed file formats of
// `avdrl-sim replay` (README, "The simulator"):
//   actions: CSV `throttle,steering`, one row per policy step, values in [-1, 1];
//   states:  CSV `substep,vehicle,x_m,y_m,heading_rad,speed_mps,lane,crashed`, sub-step 0 (the initial
//            state) and every simulation sub-step after it, numbers with 17 significant digits;
//   obs:     CSV `step,o0,...,o34,reward,terminated,truncated,ttc_s`, one row per policy step
//            (step 1 is the observation after the first action).
// Every action row is replayed, whether or not the episode terminated on the way.
#ifndef AVDRL_COMMON_SIM_REPLAY_H_
#define AVDRL_COMMON_SIM_REPLAY_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/sim/env.h"
#include "proto/sim.pb.h"

namespace avdrl::sim {

// Reads an actions CSV. InvalidArgument names the line of a missing header, a wrong column count,
// a value that is not a number or lies outside [-1, 1].
absl::StatusOr<std::vector<EgoAction>> ReadActionsCsv(const std::string& path);
absl::StatusOr<std::vector<EgoAction>> ParseActionsCsv(const std::string& text,
                                                       const std::string& source_name);

// Runs the replay, writing the states CSV to `states` and, when not null, the obs CSV to `obs`.
absl::Status Replay(const proto::Scenario& scenario, const std::vector<EgoAction>& actions,
                    std::ostream& states, std::ostream* obs);

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_REPLAY_H_
