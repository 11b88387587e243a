// ParallelCollector: avdrl-train's collection over several cores. The E env copies are split into
// contiguous groups, one per thread (PartRunner); each group is its own SimVectorEnv (copy i still
// seeded seed_base + i, its noise generator still noise[i]) stepped for the whole T steps by its
// own RolloutCollector, and the groups' batches and episodes are merged into the step-major
// layout afterwards. One hand-off per collection, never per step.
//
// The result is bit-identical to one RolloutCollector over all E copies for any thread count: the
// copies never interact, and a sample's policy outputs do not depend on the batch it is inferred
// in (common/nn/dense_kernel.h). Episodes are merged in the single collector's order (by step,
// then copy). This is the split the distributed service makes over its actors.
//
// Not thread-safe; owns its threads, envs and scratch.
#ifndef AVDRL_COMMON_RL_PARALLEL_COLLECTOR_H_
#define AVDRL_COMMON_RL_PARALLEL_COLLECTOR_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "common/rl/collector.h"
#include "common/rl/parallel.h"
#include "common/rl/rollout.h"
#include "common/rl/vector_env.h"
#include "common/sim/params.h"
#include "common/util/rng.h"

namespace avdrl::rl {

class ParallelCollector {
 public:
  // `params` must outlive this object. REQUIRES: num_envs >= 1, threads >= 1; more threads than
  // copies are not started.
  ParallelCollector(const sim::SimParams* params, int num_envs, uint64_t seed_base, int threads);

  int num_envs() const { return num_envs_; }
  int num_threads() const { return runner_.num_parts(); }

  // As RolloutCollector::Collect over all num_envs copies. REQUIRES: noise has num_envs generators
  // unless deterministic.
  void Collect(const PolicyRef& acting, const PolicyRef* labeler, bool deterministic,
               std::vector<Rng>* noise, int steps, RolloutBatch* batch,
               std::vector<sim::FinishedEpisode>* episodes);

 private:
  struct Group {
    int begin = 0, end = 0;  // env copies [begin, end)
    std::unique_ptr<SimVectorEnv> env;
    RolloutCollector collector;
    std::vector<Rng> noise;
    RolloutBatch batch;
    std::vector<sim::FinishedEpisode> episodes;
    std::vector<int> episode_steps;
  };

  const int num_envs_;
  PartRunner runner_;
  std::vector<Group> groups_;
};

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_PARALLEL_COLLECTOR_H_
