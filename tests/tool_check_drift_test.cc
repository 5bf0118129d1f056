// The drift test of `beamcal history` on hand-computed lines.
#include "estimator/tool_check_drift.h"

#include <gtest/gtest.h>

#include "estimator/chi_square.h"

namespace beamcal {
namespace {

std::vector<DriftPoint> Line(const Eigen::Vector3d& start, const Eigen::Vector3d& slope,
                             const std::vector<double>& days, double sigma) {
  std::vector<DriftPoint> points;
  for (double t : days) points.push_back({t, start + slope * t, Eigen::Vector3d::Constant(sigma)});
  return points;
}

TEST(ToolCheckDriftTest, ExactLineByHand) {
  // Days 0, 1, 2, 3 at equal weight: sum (t - 1.5)^2 = 5, so var b = sigma^2 / 5.
  const Eigen::Vector3d slope(0.02, 0.0, -0.01);
  const StatusOr<DriftTest> d = TestDrift(Line(Eigen::Vector3d::Zero(), slope, {0, 1, 2, 3}, 0.01),
                                          Eigen::Vector3d::Zero(), 0.2, 0.01);
  ASSERT_TRUE(d.ok());
  EXPECT_LT((d->slope_mm_per_day - slope).norm(), 1e-12);
  EXPECT_NEAR(d->slope_sigma.x(), 0.01 / std::sqrt(5.0), 1e-12);
  const double chi2 = (0.02 * 0.02 + 0.01 * 0.01) * 5.0 / 1e-4;  // = 25.
  EXPECT_NEAR(d->chi2, chi2, 1e-9);
  EXPECT_NEAR(d->p_value, ChiSquareSurvival(chi2, 3), 1e-12);
  EXPECT_TRUE(d->drifting);
  // Now at 3 |slope| = 0.0671 mm; the tolerance 0.2 mm is reached when
  // |slope| (3 + s) = 0.2: s = 0.2 / 0.02236 - 3 = 5.944 days.
  ASSERT_TRUE(d->days_to_tolerance.has_value());
  EXPECT_NEAR(*d->days_to_tolerance, 0.2 / slope.norm() - 3.0, 1e-9);
}

TEST(ToolCheckDriftTest, FlatIsNoDriftAndTooFewIsRefused) {
  const StatusOr<DriftTest> d =
      TestDrift(Line(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d::Zero(), {0, 1, 5}, 0.01),
                Eigen::Vector3d(1, 2, 3), 0.2, 0.01);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->chi2, 0.0);
  EXPECT_FALSE(d->drifting);
  EXPECT_FALSE(d->days_to_tolerance.has_value());
  EXPECT_FALSE(TestDrift(Line(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), {0, 1}, 0.01),
                         Eigen::Vector3d::Zero(), 0.2, 0.01)
                   .ok());
  EXPECT_FALSE(TestDrift(Line(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), {2, 2, 2}, 0.01),
                         Eigen::Vector3d::Zero(), 0.2, 0.01)
                   .ok());
}

TEST(ToolCheckDriftTest, SigmasTooSmallForTheOffsetsAreRefused) {
  // w = 1 / sigma^2 = 1e300 over 1e5 days overflows both sum w (t - tm)^2 and
  // sum w (t - tm)(y - ym): the slope inf / inf and the chi-square NaN (which
  // aborted in the chi-square survival function; a result or report with
  // such sigmas reaches it through `history`).
  const StatusOr<DriftTest> d =
      TestDrift(Line(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones(), {0, 1e5, 2e5}, 1e-150),
                Eigen::Vector3d::Zero(), 0.2, 0.01);
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.status().code(), StatusCode::kInvalidInput) << d.status().message();
}

}  // namespace
}  // namespace beamcal
