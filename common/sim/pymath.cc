#include "common/sim/pymath.h"

namespace avdrl::sim {

// Out of line, with the exponent laundered, so that no caller's constant exponent reaches pow.
double LibmPow(double x, double y) {
  asm("" : "+x"(y));
  return std::pow(x, y);
}

}  // namespace avdrl::sim
