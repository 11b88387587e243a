// The project's random number generator (simulator, initialisation, action noise, sweeps): a
// seeded 64-bit Mersenne Twister with explicitly defined conversions, so the same seed gives the
// same numbers with any compiler or standard library.
#ifndef AVDRL_COMMON_UTIL_RNG_H_
#define AVDRL_COMMON_UTIL_RNG_H_

#include <cstdint>
#include <random>
#include <sstream>
#include <string>

namespace avdrl {

// Not thread-safe; each environment copy owns one.
class Rng {
 public:
  explicit Rng(uint64_t seed = 0) : engine_(seed) {}

  void Seed(uint64_t seed) { engine_.seed(seed); }

  // Uniform in [0, 1) with 53 random bits.
  double Uniform01() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }

  // Uniform integer in [0, n) without modulo bias. REQUIRES: n > 0.
  int64_t Integer(int64_t n) {
    const uint64_t range = static_cast<uint64_t>(n);
    const uint64_t limit = UINT64_MAX - UINT64_MAX % range;
    uint64_t x;
    do {
      x = engine_();
    } while (x >= limit);
    return static_cast<int64_t>(x % range);
  }

  uint64_t Next() { return engine_(); }

  // The full engine state as text (for checkpoints) and back.
  std::string SaveState() const {
    std::ostringstream ss;
    ss << engine_;
    return ss.str();
  }
  bool LoadState(const std::string& state) {
    std::istringstream ss(state);
    ss >> engine_;
    return !ss.fail();
  }

  bool operator==(const Rng& other) const { return engine_ == other.engine_; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace avdrl

#endif  // AVDRL_COMMON_UTIL_RNG_H_
