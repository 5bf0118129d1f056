// The chi-square functions against closed forms computed by hand.
#include "estimator/chi_square.h"

#include <gtest/gtest.h>

#include <cmath>

namespace beamcal {
namespace {

TEST(ChiSquareTest, CdfMatchesTheClosedForms) {
  // dof 1: erf(sqrt(x/2)); dof 2: 1 - e^(-x/2); dof 3: erf(sqrt(x/2)) - sqrt(2x/pi) e^(-x/2).
  EXPECT_NEAR(ChiSquareCdf(1.0, 1), std::erf(std::sqrt(0.5)), 1e-14);
  EXPECT_NEAR(ChiSquareCdf(2.0, 2), 1.0 - std::exp(-1.0), 1e-14);
  EXPECT_NEAR(ChiSquareCdf(7.0, 3), 0.9281022275035348, 1e-13);
  EXPECT_NEAR(ChiSquareCdf(0.3, 3) + ChiSquareSurvival(0.3, 3), 1.0, 1e-15);
  EXPECT_EQ(ChiSquareCdf(0.0, 3), 0.0);
  EXPECT_EQ(ChiSquareSurvival(-1.0, 3), 1.0);
}

TEST(ChiSquareTest, SmallPValuesKeepTheirRelativePrecision) {
  // FORMAT.md's example: chi2 52.1 with 3 dof has p = 2.85e-11 (closed form
  // erfc(sqrt(x/2)) + sqrt(2x/pi) e^(-x/2)); 1 - CDF would lose 5 digits.
  EXPECT_NEAR(ChiSquareSurvival(52.1, 3) / 2.8516467814850763e-11, 1.0, 1e-10);
  // dof 2: e^(-x/2) far below the double epsilon of 1.
  EXPECT_NEAR(ChiSquareSurvival(1000.0, 2) / std::exp(-500.0), 1.0, 1e-10);
}

TEST(ChiSquareTest, QuantilesByTable) {
  EXPECT_NEAR(ChiSquareInverseCdf(0.99, 3), 11.344866730144373, 1e-9);
  EXPECT_NEAR(ChiSquareInverseCdf(0.95, 6), 12.591587243743977, 1e-9);
  EXPECT_NEAR(ChiSquareInverseCdf(0.999, 1), 10.827566170662733, 1e-9);
  EXPECT_NEAR(ChiSquareCdf(ChiSquareInverseCdf(0.3, 4.5), 4.5), 0.3, 1e-12);
}

// The last quantile is kept (per thread): asked again, or after another
// probability or dof, each answer is still its own table value.
TEST(ChiSquareTest, RepeatedAndAlternatingQuantilesKeepTheirValues) {
  for (int round = 0; round < 2; ++round) {
    EXPECT_NEAR(ChiSquareInverseCdf(0.99, 3), 11.344866730144373, 1e-9);
    EXPECT_NEAR(ChiSquareInverseCdf(0.99, 3), 11.344866730144373, 1e-9);
    EXPECT_NEAR(ChiSquareCdf(ChiSquareInverseCdf(0.99, 6), 6), 0.99, 1e-12);
    EXPECT_NEAR(ChiSquareInverseCdf(0.95, 6), 12.591587243743977, 1e-9);
  }
}

TEST(ChiSquareTest, NoncentralMatchesItsDefinition) {
  // dof 1: X = (z + mu)^2, so P(X <= x) = Phi(sqrt x - mu) - Phi(-sqrt x - mu);
  // mu = 3 (lambda 9), x = 6.
  EXPECT_NEAR(NoncentralChiSquareCdf(6.0, 1, 9.0), 0.2909846965140508, 1e-12);
  // dof 3 by numerical integration of the dof-1 density against the central
  // dof-2 CDF (Simpson, 2e5 steps), at the 99% quantile: lambda 10 and 20.
  const double q = 11.344866730144373;
  EXPECT_NEAR(NoncentralChiSquareCdf(q, 3, 10.0), 0.45807010102950874, 1e-9);
  EXPECT_NEAR(ChiSquarePower(3, 20.0, 0.01), 0.9136896254408408, 1e-9);
  // lambda 0 is the central distribution; power there is alpha.
  EXPECT_NEAR(NoncentralChiSquareCdf(5.0, 3, 0.0), ChiSquareCdf(5.0, 3), 1e-15);
  EXPECT_NEAR(ChiSquarePower(3, 0.0, 0.01), 0.01, 1e-12);
  // A large non-centrality (the sum runs from the Poisson mode both ways).
  EXPECT_NEAR(ChiSquarePower(3, 2000.0, 0.01), 1.0, 1e-12);
  EXPECT_NEAR(NoncentralChiSquareCdf(2003.0, 3, 2000.0), 0.5, 0.01);
}

// By hand: P(X >= 2), n = 3, p = 0.5 is (3 + 1) / 8; P(X >= 3), n = 12,
// p = 1e-3 is C(12, 3) p^3 (1 - p)^9 + C(12, 4) p^4 (1 - p)^8 + ... =
// 2.18028e-7 + 4.9105e-10 + ... = 2.18520e-7 (to 6 digits); the tail of a large n sums to the
// complement of its head: P(X >= 1) = 1 - (1 - p)^n, to the rounding of
// lgamma(n + 1) = 1.05e6 (2e-10), which the exponential makes relative.
TEST(ChiSquareTest, BinomialSurvivalByHand) {
  EXPECT_NEAR(BinomialSurvival(2, 3, 0.5), 0.5, 1e-15);
  EXPECT_NEAR(BinomialSurvival(3, 12, 1e-3) / 2.18520e-7, 1.0, 1e-5);
  EXPECT_NEAR(BinomialSurvival(1, 100000, 1e-3), 1.0 - std::pow(1.0 - 1e-3, 100000), 1e-9);
  EXPECT_NEAR(BinomialSurvival(100, 100000, 1e-3), 0.5, 0.03);  // The mean.
  // Far below the mean of a million tests: every term of the head
  // underflows, and the tail is 1.
  EXPECT_EQ(BinomialSurvival(1, 1000000, 1e-3), 1.0);
  EXPECT_NEAR(BinomialSurvival(2, 3, 0.5) + BinomialSurvival(1, 3, 0.5) - 1.0, 0.375, 1e-15);
  EXPECT_EQ(BinomialSurvival(0, 10, 0.3), 1.0);
  EXPECT_EQ(BinomialSurvival(11, 10, 0.3), 0.0);
}

}  // namespace
}  // namespace beamcal
