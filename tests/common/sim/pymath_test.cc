#include "common/sim/pymath.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "gtest/gtest.h"

namespace avdrl::sim {
namespace {

TEST(NotZero, KeepsLargeValuesAndSnapsSmallOnesToSignedEpsilon) {
  EXPECT_EQ(NotZero(0.5), 0.5);
  EXPECT_EQ(NotZero(-0.5), -0.5);
  EXPECT_EQ(NotZero(0.0), 0.01);
  EXPECT_EQ(NotZero(0.01), 0.01);     // |x| > eps is strict: 0.01 itself snaps (to +eps)
  EXPECT_EQ(NotZero(-0.01), -0.01);
  EXPECT_EQ(NotZero(-0.005), -0.01);
  EXPECT_EQ(NotZero(0.005), 0.01);
  EXPECT_EQ(NotZero(-0.0), 0.01);     // x >= 0 holds for -0.0
}

TEST(WrapToPi, UsesFloorModuloForNegativeAngles) {
  // Python: ((x + pi) % (2 pi)) - pi lies in [-pi, pi) for any x; C's fmod would give (-3pi, pi).
  // Golden values printed by Python for ((x + math.pi) % (2 * math.pi)) - math.pi.
  EXPECT_EQ(WrapToPi(-3.5), 2.7831853071795862);
  EXPECT_EQ(WrapToPi(3.5), -2.7831853071795862);
  EXPECT_EQ(WrapToPi(-10.0), 2.5663706143591725);
  EXPECT_EQ(WrapToPi(0.3), 0.2999999999999998);
  EXPECT_EQ(WrapToPi(kPi), -kPi);  // pi maps to -pi: the interval is half-open
  const double naive = std::fmod(-3.5 + kPi, 2 * kPi) - kPi;
  EXPECT_LT(naive, -kPi);  // the truncating version leaves the interval
  for (double x = -20; x < 20; x += 0.37) {
    const double w = WrapToPi(x);
    EXPECT_GE(w, -kPi);
    EXPECT_LT(w, kPi);
  }
}

TEST(PyMod, HasTheSignOfTheDivisor) {
  EXPECT_DOUBLE_EQ(PyMod(-0.25, 1.0), 0.75);
  EXPECT_DOUBLE_EQ(PyMod(1.25, 1.0), 0.25);
  EXPECT_EQ(PyMod(2.0, 1.0), 0.0);
  // Golden value (docs/simulator.md section 16): IDMVehicle's timer at (130, 0).
  EXPECT_EQ(PyMod((130.0 + 0.0) * kPi, 1.0), 0.40704496667308376);
}

TEST(Lmap, MapsLinearlyWithoutClipping) {
  EXPECT_DOUBLE_EQ(Lmap(0.5, -1, 1, -5, 5), 2.5);
  EXPECT_DOUBLE_EQ(Lmap(2.0, -1, 1, -5, 5), 10.0);
  EXPECT_DOUBLE_EQ(Lmap(25, 20, 30, 0, 1), 0.5);
}

TEST(NpPow, IsLibmPowNotMultiplication) {
  // glibc's pow(x, 2) is not always the correctly rounded x * x; highway-env's np.power uses pow.
  // Golden values printed by Python: math.pow(x, 2) (= np.power) and x * x.
  const double x = 25.062019565652427 / 29.308707690355703;
  EXPECT_EQ(NpPow(x, 2), 0.7312043904102293);
  EXPECT_EQ(x * x, 0.7312043904102294);
}

// The oracle: libm's pow with an exponent the compiler cannot see (GCC rewrites pow(x, 2.0) as
// x * x), independent of pymath's LibmPow.
double OraclePow(double x, double y) {
  volatile double hidden = y;
  return std::pow(x, hidden);
}

TEST(NpPow, SquaresEqualLibmPowBitForBit) {
  // The oracle is libm's pow itself, on the ranges the simulator squares (IDM gap ratios around
  // 0..10) and on random doubles of every magnitude; the shortcut must also be taken often.
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> ratio(0.0, 10.0);
  std::uniform_int_distribution<uint64_t> bits;
  int64_t mismatches = 0, shortcuts = 0;
  constexpr int kDraws = 2'000'000;
  for (int i = 0; i < kDraws; ++i) {
    const double x = i % 2 == 0 ? ratio(gen) : std::bit_cast<double>(bits(gen));
    const double want = OraclePow(x, 2.0);
    const double got = NpPow(x, 2.0);
    if (std::bit_cast<uint64_t>(got) != std::bit_cast<uint64_t>(want) && !(std::isnan(got) && std::isnan(want))) {
      ++mismatches;
    }
    if (i % 2 == 0 && SquareShortcutApplies(x)) ++shortcuts;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(shortcuts, kDraws / 2 * 0.7);  // |e| < 0.4 ulp: about 80% of squares
  // Hard cases: exact squares near a rounding midpoint (x = m + 2^-27-ish), powers of two,
  // zeros, infinities, NaN, the extremes.
  for (double x : {0.0, -0.0, 1.0, 2.0, 0.5, -3.0, 1e-200, 1e200, 1e-160, 1e160,
                   std::numeric_limits<double>::min(), std::numeric_limits<double>::max(),
                   std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::infinity(),
                   -std::numeric_limits<double>::infinity(), 25.062019565652427 / 29.308707690355703}) {
    EXPECT_EQ(std::bit_cast<uint64_t>(NpPow(x, 2.0)), std::bit_cast<uint64_t>(OraclePow(x, 2.0))) << x;
  }
  EXPECT_TRUE(std::isnan(NpPow(std::numeric_limits<double>::quiet_NaN(), 2.0)));
  for (int i = 0; i < 200000; ++i) {
    // 1 + k 2^-26 + 2^-53-ish: squares whose low bits sit at a midpoint.
    const double x = 1.0 + std::ldexp(static_cast<double>(i), -26) + std::ldexp(1.0, -53);
    EXPECT_EQ(std::bit_cast<uint64_t>(NpPow(x, 2.0)), std::bit_cast<uint64_t>(OraclePow(x, 2.0))) << x;
  }
  // Other exponents are pow's.
  EXPECT_EQ(NpPow(0.8, 4.2), OraclePow(0.8, 4.2));
}

}  // namespace
}  // namespace avdrl::sim
