// Where every random stream of a run comes from: one run seed (TrainConfig.seed) and a stream id.
// avdrl-train and the distributed service derive their generators with these functions, so that a
// distributed run whose actors own ranges of global env indices draws the same numbers.
#ifndef AVDRL_COMMON_RL_SEEDS_H_
#define AVDRL_COMMON_RL_SEEDS_H_

#include <cstdint>

#include "common/nn/random.h"

namespace avdrl::rl {

enum SeedStream : uint64_t {
  kStreamInit = 1,         // parameter initialisation
  kStreamLearner = 2,      // minibatch shuffling
  kStreamActionNoise = 3,  // per env copy: action sampling
  kStreamEnv = 4,          // environment copies
  kStreamEnvResume = 5,    // environment copies restarted by a resume
};

inline uint64_t InitSeed(uint64_t run_seed) { return nn::DeriveSeed(run_seed, kStreamInit, 0); }
inline uint64_t LearnerSeed(uint64_t run_seed) { return nn::DeriveSeed(run_seed, kStreamLearner, 0); }
// Env copy with global index i draws its action noise from Rng(ActionNoiseSeed(seed, i)).
inline uint64_t ActionNoiseSeed(uint64_t run_seed, uint64_t global_env_index) {
  return nn::DeriveSeed(run_seed, kStreamActionNoise, global_env_index);
}
// Env copy with global index i is sim::HighwayEnv::Reset(EnvSeedBase(seed) + i), i.e. a
// sim::VecEnv(params, n, EnvSeedBase(seed) + first_index) for the copies first_index ...
inline uint64_t EnvSeedBase(uint64_t run_seed) { return nn::DeriveSeed(run_seed, kStreamEnv, 0); }
// After a resume at `policy_version` the environment copies restart from this base (episode
// states are not checkpointed).
inline uint64_t ResumeEnvSeedBase(uint64_t run_seed, uint64_t policy_version) {
  return nn::DeriveSeed(run_seed, kStreamEnvResume, policy_version);
}

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_SEEDS_H_
