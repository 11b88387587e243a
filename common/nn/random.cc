#include "common/nn/random.h"

#include <cmath>
#include <numbers>

namespace avdrl::nn {

double StandardNormal(Rng* rng) {
  const double u1 = rng->Uniform01();
  const double u2 = rng->Uniform01();
  return std::sqrt(-2.0 * std::log(1.0 - u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace avdrl::nn
