#include "common/sim/pymath.h"

#include <cmath>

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

}  // namespace
}  // namespace avdrl::sim
