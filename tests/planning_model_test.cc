#include "motions/planning_model.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace beamcal {
namespace {

// NormQuantile95 as it is defined: the 3801st smallest |L v| of the 4000
// fixed samples v (L the Cholesky factor of the covariance).
double QuantileByDefinition(const Eigen::Matrix3d& covariance) {
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Eigen::Vector3d> samples(4000);
  for (auto& v : samples) v = Eigen::Vector3d(n(rng), n(rng), n(rng));
  const Eigen::Matrix3d l =
      Eigen::LLT<Eigen::Matrix3d>(0.5 * (covariance + covariance.transpose())).matrixL();
  std::vector<double> norms;
  for (const auto& v : samples) norms.push_back((l * v).norm());
  std::nth_element(norms.begin(), norms.begin() + 3800, norms.end());
  return norms[3800];
}

TEST(NormQuantile95Test, IsTheDefinitionsQuantileBitForBit) {
  // The planner's decisions follow these numbers: the fast form must not
  // move them by a rounding (scales from 1e-6 to 1e2 mm, any correlation).
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 300; ++trial) {
    Eigen::Matrix3d a;
    for (int i = 0; i < 9; ++i) a(i) = n(rng) * std::exp(3.0 * n(rng));
    const Eigen::Matrix3d covariance = 1e-4 * a * a.transpose();
    EXPECT_EQ(NormQuantile95(covariance), QuantileByDefinition(covariance)) << trial;
  }
}

TEST(NormQuantile95Test, OfAnIsotropicGaussianIsItsChiQuantile) {
  // |e| / sigma of a 3-d standard normal is chi with 3 degrees of freedom,
  // whose p95 is 2.7955; 4000 samples give it to about 2%.
  EXPECT_NEAR(NormQuantile95(Eigen::Matrix3d::Identity() * 4.0), 2.0 * 2.7955, 0.02 * 5.6);
}

TEST(NormQuantile95Test, IsInfiniteWithoutAPositiveDefiniteCovariance) {
  Eigen::Matrix3d singular = Eigen::Matrix3d::Zero();
  singular(0, 0) = 1.0;
  EXPECT_TRUE(std::isinf(NormQuantile95(-Eigen::Matrix3d::Identity())));
  EXPECT_TRUE(std::isinf(NormQuantile95(singular)));
}

}  // namespace
}  // namespace beamcal
