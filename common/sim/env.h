// HighwayEnv: one episode of the highway with the continuous-action ego, as highway-env's
// AbstractEnv/HighwayEnv run it (docs/simulator.md section 10), plus the paper's observation and
// reward (sections 11-13).
//
// The environment owns the episode protocol: the clock, the policy-step / sub-step loop,
// `terminated` (crash, or off-road when offroad_terminal) kept apart from `truncated` (time limit),
// and the episode statistics. It is a copyable value (branch a scenario by copying it).
#ifndef AVDRL_COMMON_SIM_ENV_H_
#define AVDRL_COMMON_SIM_ENV_H_

#include <cstdint>
#include <memory>

#include "common/sim/observation.h"
#include "common/sim/params.h"
#include "common/util/rng.h"
#include "common/sim/traffic.h"

namespace avdrl::sim {

// The policy's action, each component in [-1, 1] (values outside are clipped).
struct EgoAction {
  double throttle = 0;  // maps linearly to [-max_accel, max_accel] m/s^2
  double steering = 0;  // maps linearly to [-max_steering, max_steering] rad
};

// What a finished (or running) episode did.
struct EpisodeStats {
  double episode_return = 0;
  int length = 0;               // policy steps
  bool crashed = false;
  bool offroad = false;
  double distance_m = 0;        // ego x now minus ego x at reset
  double mean_speed_mps = 0;    // mean forward speed over the policy steps
  double speed_sum_mps = 0;     // running sum behind mean_speed_mps
};

struct StepResult {
  double reward = 0;
  bool terminated = false;
  bool truncated = false;
  double ttc_s = 0;  // time to collision with the same-lane leader after the step
};

class HighwayEnv {
 public:
  // `params` must outlive the environment (it is shared, read-only, by many copies).
  explicit HighwayEnv(const SimParams* params) : params_(params), traffic_(*params) {}

  const SimParams& params() const { return *params_; }

  // Seeds the environment's generator and starts an episode (gymnasium's reset(seed=...)).
  void Reset(uint64_t seed);
  // Starts a new episode drawing from the generator where the last one left it.
  void ResetNext();
  // Starts an episode from an exact scene (vehicle 0 must be the ego); draws no random numbers.
  void ResetTo(const Traffic& traffic);

  // One policy step: the action is applied on the first sub-step and held for the policy step.
  StepResult Step(const EgoAction& action);
  // Same, calling on_substep(substep_index) after every simulation sub-step (for replays).
  template <typename F>
  StepResult StepWith(const EgoAction& action, F&& on_substep);

  // The current observation, 35 floats (7 x 5 row-major).
  void Observe(float* out) const { sim::Observe(*params_, traffic_, kEgo, out); }

  const Traffic& traffic() const { return traffic_; }
  Traffic& mutable_traffic() { return traffic_; }
  const Vehicle& ego() const { return traffic_.vehicles()[kEgo]; }
  const EpisodeStats& stats() const { return stats_; }
  double time_s() const { return time_s_; }
  int64_t substeps() const { return substeps_; }
  Rng& rng() { return rng_; }
  const Rng& rng() const { return rng_; }

  // The reward of the current state for a step that applied `action` (clipped).
  double ComputeReward(const EgoAction& action, double ttc_s) const;

  static constexpr int kEgo = 0;

 private:
  void BeginEpisode();
  void ApplyAction(const EgoAction& action);
  void SubStep() {
    traffic_.Act(*params_);
    traffic_.Step(*params_, params_->dt_s);
    ++substeps_;
  }
  StepResult FinishStep(const EgoAction& action);

  const SimParams* params_;  // not owned
  Traffic traffic_;
  Rng rng_;
  double time_s_ = 0;
  int64_t substeps_ = 0;
  double start_x_m_ = 0;
  EpisodeStats stats_;
};

template <typename F>
StepResult HighwayEnv::StepWith(const EgoAction& action, F&& on_substep) {
  time_s_ += params_->policy_dt_s;
  for (int frame = 0; frame < params_->frames; ++frame) {
    if (substeps_ % params_->frames == 0) ApplyAction(action);
    SubStep();
    on_substep(substeps_);
  }
  return FinishStep(action);
}

inline StepResult HighwayEnv::Step(const EgoAction& action) {
  return StepWith(action, [](int64_t) {});
}

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_ENV_H_
