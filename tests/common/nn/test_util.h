// Shared helpers of the nn and rl tests: random tensors and observations.
#ifndef AVDRL_TESTS_COMMON_NN_TEST_UTIL_H_
#define AVDRL_TESTS_COMMON_NN_TEST_UTIL_H_

#include <cstdint>
#include <cstring>
#include <vector>

#include "common/nn/layers.h"
#include "common/nn/model_spec.h"
#include "common/util/rng.h"

namespace avdrl::testing {

template <typename T>
nn::Matrix<T> RandomMatrix(int rows, int cols, Rng* rng, double scale = 1.0) {
  nn::Matrix<T> m(rows, cols);
  for (int c = 0; c < cols; ++c) {
    for (int r = 0; r < rows; ++r) m(r, c) = static_cast<T>(rng->Uniform(-scale, scale));
  }
  return m;
}

template <typename T>
std::vector<T> RandomVector(int64_t n, Rng* rng, double scale = 1.0) {
  std::vector<T> v(static_cast<size_t>(n));
  for (T& x : v) x = static_cast<T>(rng->Uniform(-scale, scale));
  return v;
}

// Observations like the simulator's (batch x 35, row-major): the ego row present, each other row
// present with probability 1/2 and otherwise all zeros, features in [-1, 1]. With
// `absent_garbage`, absent rows get random non-presence features instead of zeros (a presence
// below 0.5 still marks them absent).
inline std::vector<float> RandomObservations(int batch, Rng* rng, bool absent_garbage = false) {
  std::vector<float> obs(static_cast<size_t>(batch) * nn::kObservationSize, 0.0f);
  for (int b = 0; b < batch; ++b) {
    for (int j = 0; j < nn::kObservationRows; ++j) {
      float* row = obs.data() + b * nn::kObservationSize + j * nn::kObservationColumns;
      const bool present = j == 0 || rng->Uniform01() < 0.5;
      if (present || absent_garbage) {
        row[0] = present ? 1.0f : static_cast<float>(rng->Uniform(0.0, 0.49));
        for (int k = 1; k < nn::kObservationColumns; ++k) {
          row[k] = static_cast<float>(rng->Uniform(-1.0, 1.0));
        }
      }
    }
  }
  return obs;
}

// Sets row `row` of sample b absent (all zeros).
inline void MakeAbsent(std::vector<float>* obs, int b, int row) {
  std::memset(obs->data() + b * nn::kObservationSize + row * nn::kObservationColumns, 0,
              sizeof(float) * nn::kObservationColumns);
}

template <typename To, typename From>
std::vector<To> Cast(const std::vector<From>& v) {
  return std::vector<To>(v.begin(), v.end());
}

inline bool SameBits(const float* a, const float* b, int64_t n) {
  if (n == 0) return true;
  return std::memcmp(a, b, sizeof(float) * static_cast<size_t>(n)) == 0;
}

}  // namespace avdrl::testing

#endif  // AVDRL_TESTS_COMMON_NN_TEST_UTIL_H_
