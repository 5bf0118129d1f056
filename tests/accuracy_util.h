// The Monte Carlo of the joint estimate's accuracy tests: over sessions of
// random cells, the mean of |dt|^2 / trace(CRLB_t) (1 for an efficient
// estimator) and the mean NEES of the 9 unknowns (9 if the reported
// covariance is truthful), with the bound at the session's declared noise
// (the sensor's and the robot's).
#ifndef BEAMCAL_TESTS_ACCURACY_UTIL_H_
#define BEAMCAL_TESTS_ACCURACY_UTIL_H_

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "estimator/covariance.h"
#include "estimator/joint_estimator.h"
#include "sim/scenario.h"
#include "tests/synthetic.h"

namespace beamcal {

struct Accuracy {
  double mean_ratio_to_bound = 0.0;  // Mean of |dt|^2 / trace(CRLB_t).
  double mean_nees = 0.0;
  double rmse_mm = 0.0;
  double bound_rmse_mm = 0.0;
  int sessions = 0;
};

template <typename MakeSession>
Accuracy MonteCarlo(int trials, uint64_t seed, MakeSession make) {
  std::mt19937_64 rng(seed);
  Accuracy a;
  double sum_sq = 0.0, sum_bound = 0.0;
  for (int trial = 0; trial < trials; ++trial) {
    Scenario s = RandomScenario(&rng);
    const Session session = make(&s, &rng);
    JointEstimate details;
    const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions(), &details);
    EXPECT_TRUE(r.ok()) << r.status().message();
    if (!r.ok()) continue;
    const StatusOr<CramerRaoBound> bound =
        ComputeCramerRaoBound(session, TruthParameters(s), ProblemOptions::WithNoiseOf(session));
    EXPECT_TRUE(bound.ok());
    if (!bound.ok()) continue;
    const Eigen::Vector3d dt = details.parameters.tcp_in_flange[0] - s.tools[0].tcp_in_flange;
    const double bound_trace = bound->ToolCovariance(s.tools[0].name).trace();
    a.mean_ratio_to_bound += dt.squaredNorm() / bound_trace;
    sum_sq += dt.squaredNorm();
    sum_bound += bound_trace;

    Eigen::Matrix<double, 9, 1> e;
    e << LogSO3(details.parameters.base_from_sensor.RotationMatrix() *
                s.base_from_sensor.RotationMatrix().transpose()),
        details.parameters.base_from_sensor.translation - s.base_from_sensor.translation, dt;
    a.mean_nees += e.dot(details.covariance.topLeftCorner<9, 9>().ldlt().solve(e));
    ++a.sessions;
  }
  a.mean_ratio_to_bound /= a.sessions;
  a.mean_nees /= a.sessions;
  a.rmse_mm = std::sqrt(sum_sq / a.sessions);
  a.bound_rmse_mm = std::sqrt(sum_bound / a.sessions);
  return a;
}

}  // namespace beamcal

#endif  // BEAMCAL_TESTS_ACCURACY_UTIL_H_
