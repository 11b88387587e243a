// Runs evaluation episodes of a policy and records their traces (proto::EpisodeTrace).
//
// Episode k is seeded with seed + k (HighwayEnv::Reset), so every model evaluated with the same
// seed faces the same initial scenes. Actions are the policy's mean unless `stochastic`; then
// they are drawn from the Gaussian with an Rng seeded by SplitMix64(seed + k), one generator per
// episode, so results never depend on the number of threads or the order episodes finish in.
#ifndef AVDRL_EVALUATOR_EPISODE_RUNNER_H_
#define AVDRL_EVALUATOR_EPISODE_RUNNER_H_

#include <atomic>
#include <cstdint>
#include <functional>

#include "absl/status/status.h"
#include "common/sim/env.h"
#include "common/util/rng.h"
#include "evaluator/checkpoint_source.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

struct EpisodeOptions {
  uint64_t seed = 0;        // episode k uses seed + k
  bool stochastic = false;  // sample actions instead of taking the mean
};

// The policy's decisions in a running episode, one step at a time: what RunEpisode and the
// interventions' branches (evaluator/intervene.h) drive with. Not thread-safe (one per thread).
class PolicyDriver {
 public:
  // `noise_seed` seeds the generator of stochastic actions (and of the random scripted driver).
  PolicyDriver(const EvalPolicy& policy, uint64_t noise_seed, bool stochastic);

  // The action for env's current state, whose observation is `obs` (35 floats). Records the
  // raw and clipped action, the value estimate and the attention weights into *step; returns the
  // action the simulator executes (the clipped one, as float, for a network).
  sim::EgoAction Decide(const sim::HighwayEnv& env, const float* obs, proto::TraceStep* step);

 private:
  const EvalPolicy& policy_;
  Rng noise_;
  bool stochastic_;
  nn::InferenceWorkspace<float> ws_;
  nn::PolicyOutputs<float> out_;
};

// Whether `obs` (35 floats), re-simulated at step t of `episode`, equals the trace's observation
// float for float. FailedPrecondition naming the episode, step, slot and column otherwise (another
// checkpoint or simulator than the one that recorded the trace), or when the trace has no
// observation at t. Replays (replay.h) and interventions (intervene.h) check every step with it.
absl::Status CheckReplayedObservation(const proto::EpisodeTrace& episode, int t, const float* obs);

// Plays episode k to its end (termination or the time limit) and returns its trace.
proto::EpisodeTrace RunEpisode(const EvalPolicy& policy, int k, const EpisodeOptions& options);

struct BatchOptions {
  EpisodeOptions episode;
  int episodes = 100;
  int threads = 1;                          // worker threads (>= 1)
  const std::atomic<bool>* stop = nullptr;  // when set and true, no new episode is started
};

// Runs episodes 0..episodes-1 on `threads` workers. `sink` receives every trace in episode order
// and `progress(done, total)` is called after each, both on the calling thread. Returns the first
// error of `sink` (after stopping the workers), Cancelled when `stop` was raised, else OK.
// Memory: traces that finish ahead of an earlier, still running episode wait in a buffer.
absl::Status RunEpisodes(const EvalPolicy& policy, const BatchOptions& options,
                         const std::function<absl::Status(proto::EpisodeTrace)>& sink,
                         const std::function<void(int, int)>& progress = nullptr);

// SplitMix64 (Steele, Lea, Flood 2014): decorrelates nearby seeds.
uint64_t SplitMix64(uint64_t x);

// The trace header for a run of `policy` with these options.
proto::TraceHeader MakeTraceHeader(const EvalPolicy& policy, const BatchOptions& options);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_EPISODE_RUNNER_H_
