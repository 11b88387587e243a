// Numerical helpers with highway-env's (Python/numpy) semantics, so that the port matches it to the
// last bit where the operations allow (highway_env/utils.py).
#ifndef AVDRL_COMMON_SIM_PYMATH_H_
#define AVDRL_COMMON_SIM_PYMATH_H_

#include <bit>
#include <cmath>
#include <cstdint>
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

// Whether NpPow(x, 2) may return x * x without calling pow: glibc's pow (the Arm
// optimized-routines algorithm, glibc >= 2.28) is documented to be within 0.54 ULP of the exact
// result. x * x is the double nearest the exact square p + e (e exact, by FMA); its neighbours lie
// (1 ulp - |e|) away. When |e| < 0.4 ulp, every neighbour is more than 0.54 ulp from the exact
// square, so pow must return x * x too. Powers of two (whose lower neighbour is half an ulp
// away), zero, subnormal, huge and non-finite results take libm's pow.
inline bool SquareShortcutApplies(double x) {
  const double p = x * x;
  const uint64_t bits = std::bit_cast<uint64_t>(p);
  const int biased_exponent = static_cast<int>((bits >> 52) & 0x7ff);
  // Normal, far from overflow and underflow, mantissa not all zero (not a power of two).
  if (biased_exponent < 100 || biased_exponent > 2000 || (bits & ((uint64_t{1} << 52) - 1)) == 0) {
    return false;
  }
  const double e = std::fma(x, x, -p);  // exact: x * x = p + e
  const double ulp = std::bit_cast<double>(static_cast<uint64_t>(biased_exponent - 52) << 52);
  return std::abs(e) < 0.4 * ulp;
}

// libm's pow with the exponent hidden from the compiler (GCC rewrites pow(x, 2.0) as x * x when it
// can see the 2).
double LibmPow(double x, double y);

// np.power on float64 scalars: libm's pow, even for an exponent of 2 (glibc's pow(x, 2) is not
// always the correctly rounded x * x). For y == 2 it returns x * x where that provably equals
// pow's result (SquareShortcutApplies), which is about 80% of the time and several times cheaper.
// Requires -ffp-contract=off (the project's flags), so that x * x is not fused into anything.
inline double NpPow(double x, double y) {
  if (y == 2.0 && SquareShortcutApplies(x)) return x * x;
  return LibmPow(x, y);
}

// np.clip for scalars.
inline double Clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_PYMATH_H_
