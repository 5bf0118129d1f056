// Monte Carlo accuracy of the joint estimate (ctest label "accuracy").
//
// Efficiency: for an efficient estimator E|dt|^2 = trace(CRLB_t) in every
// session, so the mean over sessions of |dt|^2 / trace(CRLB_t) is 1. Per
// session that ratio has a relative spread of about sqrt(2/3) = 0.82 (a
// 3-dof chi-square, near-isotropic); over 2000 sessions the mean has a
// standard error of 0.82 / sqrt(2000) = 1.8%, so the 5% goal of issue 5 is
// 2.7 standard errors.
// Consistency: the NEES e^T C^-1 e of the 9 estimated unknowns with the
// reported covariance C is chi-square with 9 dof if C is truthful; its mean
// over 2000 sessions has a standard error of sqrt(18 / 2000) = 0.095, i.e.
// 1% of 9, far inside the 15% tolerance.
#include <gtest/gtest.h>

#include <random>

#include "tests/accuracy_util.h"

namespace beamcal {
namespace {

TEST(JointAccuracyTest, GeneralMotionsAreEfficientAndConsistent) {
  const Accuracy a = MonteCarlo(2000, 101, [](Scenario* s, std::mt19937_64* rng) {
    GeneralMotionOptions g;  // 12 poses, sigma 0.01 mm per axis.
    return MakeGeneralSession(*s, g, rng);
  });
  RecordProperty("mean_ratio_to_bound", std::to_string(a.mean_ratio_to_bound));
  RecordProperty("mean_nees", std::to_string(a.mean_nees));
  std::printf(
      "general motions: %d sessions, tool RMSE %.5f mm, bound %.5f mm, mean |dt|^2/CRLB %.4f, "
      "mean NEES %.3f (9 dof)\n",
      a.sessions, a.rmse_mm, a.bound_rmse_mm, a.mean_ratio_to_bound, a.mean_nees);
  EXPECT_EQ(a.sessions, 2000);
  EXPECT_NEAR(a.mean_ratio_to_bound, 1.0, 0.05);
  EXPECT_NEAR(a.mean_nees, 9.0, 0.15 * 9.0);
}

}  // namespace
}  // namespace beamcal
