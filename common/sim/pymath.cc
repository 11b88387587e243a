#include "common/sim/pymath.h"

namespace avdrl::sim {

double NpPow(double x, double y) { return std::pow(x, y); }

}  // namespace avdrl::sim
