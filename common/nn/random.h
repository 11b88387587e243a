// Seed derivation and Gaussian draws on Rng, defined operation by operation so that every
// process (avdrl-train, the distributed actors and learner) draws the same numbers from the same
// seeds, whatever the compiler or standard library (no std::normal_distribution).
#ifndef AVDRL_COMMON_NN_RANDOM_H_
#define AVDRL_COMMON_NN_RANDOM_H_

#include <cstdint>

#include "common/util/rng.h"

namespace avdrl::nn {

// SplitMix64's finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mix.
inline uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// The seed of stream `stream`, element `index`, of a run seeded with `seed`: distinct streams and
// indices give unrelated sequences.
inline uint64_t DeriveSeed(uint64_t seed, uint64_t stream, uint64_t index) {
  return Mix64(Mix64(Mix64(seed) ^ stream) ^ index);
}

// A standard normal draw by Box-Muller from two Uniform01 draws u1, u2 (in that order):
//   z = sqrt(-2 ln(1 - u1)) * cos(2 pi u2)
// (1 - u1 is in (0, 1], so the logarithm is finite.) Only the cosine branch is used, so each draw
// consumes exactly two uniforms and the generator carries no hidden state.
double StandardNormal(Rng* rng);

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_RANDOM_H_
