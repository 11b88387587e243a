// Numerical helpers with highway-env's (Python/numpy) semantics, so that the port matches it to the
// last bit where the operations allow (highway_env/utils.py).
#ifndef AVDRL_COMMON_SIM_PYMATH_H_
#define AVDRL_COMMON_SIM_PYMATH_H_

#include <cmath>
#include <numbers>

namespace avdrl::sim {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kHalfPi = std::numbers::pi / 2;

// utils.not_zero: x if |x| > eps, else +eps for x >= 0 and -eps otherwise.
inline double NotZero(double x, double eps = 1e-2) {
  if (std::abs(x) > eps) return x;
  return x >= 0 ? eps : -eps;
}

// Python's float modulo: the result has the sign of the divisor (floor semantics), unlike std::fmod.
inline double PyMod(double x, double y) {
  double mod = std::fmod(x, y);
  if (mod != 0.0) {
    if ((y < 0) != (mod < 0)) mod += y;
  } else {
    mod = std::copysign(0.0, y);
  }
  return mod;
}

// utils.wrap_to_pi: ((x + pi) mod 2 pi) - pi with floor modulo, in [-pi, pi).
inline double WrapToPi(double x) { return PyMod(x + kPi, 2 * kPi) - kPi; }

// utils.lmap: y0 + (v - x0) (y1 - y0) / (x1 - x0), evaluated in Python's order, no clipping.
inline double Lmap(double v, double x0, double x1, double y0, double y1) {
  return y0 + (v - x0) * (y1 - y0) / (x1 - x0);
}

// np.power on float64 scalars: libm's pow, even for an exponent of 2 (glibc's pow(x, 2) is not always
// the correctly rounded x * x). Defined out of line so the compiler cannot rewrite it as x * x.
double NpPow(double x, double y);

// np.clip for scalars.
inline double Clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_PYMATH_H_
