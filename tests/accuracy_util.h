// The Monte Carlo of the joint estimate's accuracy tests: over sessions of
// random cells, the mean of |dt|^2 / trace(CRLB_t) (1 for an efficient
// estimator) and the mean NEES of the 9 unknowns (9 if the reported
// covariance is truthful), with the bound at the session's declared noise
// (the sensor's and the robot's), and of the latency where it is estimated.
#ifndef BEAMCAL_TESTS_ACCURACY_UTIL_H_
#define BEAMCAL_TESTS_ACCURACY_UTIL_H_

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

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

// Over `trials` cells of make_scenario(&rng), each session make(&scenario,
// &rng) estimated with `joint`. With joint.estimate_latency the bound is
// taken at the true latency `latency_ms` with the latency estimated, and the
// NEES has its 10th unknown.
template <typename MakeScenario, typename MakeSession>
Accuracy MonteCarloOver(int trials, uint64_t seed, MakeScenario make_scenario, MakeSession make,
                        const JointEstimatorOptions& joint = JointEstimatorOptions(),
                        double latency_ms = 0.0) {
  std::mt19937_64 rng(seed);
  Accuracy a;
  double sum_sq = 0.0, sum_bound = 0.0;
  for (int trial = 0; trial < trials; ++trial) {
    Scenario s = make_scenario(&rng);
    const Session session = make(&s, &rng);
    JointEstimate details;
    const StatusOr<CalibrationResult> r = EstimateJoint(session, joint, &details);
    EXPECT_TRUE(r.ok()) << r.status().message();
    if (!r.ok()) continue;
    CalibrationParameters truth = TruthParameters(s);
    ProblemOptions bound_options = ProblemOptions::WithNoiseOf(session);
    if (joint.estimate_latency) {
      truth.latency_ms = latency_ms;
      bound_options.estimate_latency = true;
    }
    const StatusOr<CramerRaoBound> bound = ComputeCramerRaoBound(session, truth, bound_options);
    EXPECT_TRUE(bound.ok());
    if (!bound.ok()) continue;
    const Eigen::Vector3d dt = details.parameters.tcp_in_flange[0] - s.tools[0].tcp_in_flange;
    const double bound_trace = bound->ToolCovariance(s.tools[0].name).trace();
    a.mean_ratio_to_bound += dt.squaredNorm() / bound_trace;
    sum_sq += dt.squaredNorm();
    sum_bound += bound_trace;

    const int size = joint.estimate_latency ? 10 : 9;
    Eigen::VectorXd e(size);
    e.head<3>() = LogSO3(details.parameters.base_from_sensor.RotationMatrix() *
                         s.base_from_sensor.RotationMatrix().transpose());
    e.segment<3>(3) =
        details.parameters.base_from_sensor.translation - s.base_from_sensor.translation;
    e.segment<3>(6) = dt;
    if (joint.estimate_latency) e(9) = details.parameters.latency_ms - latency_ms;
    // The 9 unknowns lead the layout and the latency closes it.
    std::vector<int> rows = {0, 1, 2, 3, 4, 5, 6, 7, 8};
    if (joint.estimate_latency) rows.push_back(static_cast<int>(details.covariance.rows()) - 1);
    Eigen::MatrixXd covariance(size, size);
    for (int i = 0; i < size; ++i)
      for (int j = 0; j < size; ++j) covariance(i, j) = details.covariance(rows[i], rows[j]);
    a.mean_nees += e.dot(covariance.ldlt().solve(e));
    ++a.sessions;
  }
  a.mean_ratio_to_bound /= a.sessions;
  a.mean_nees /= a.sessions;
  a.rmse_mm = std::sqrt(sum_sq / a.sessions);
  a.bound_rmse_mm = std::sqrt(sum_bound / a.sessions);
  return a;
}

// Over random cells (RandomScenario).
template <typename MakeSession>
Accuracy MonteCarlo(int trials, uint64_t seed, MakeSession make) {
  return MonteCarloOver(
      trials, seed, [](std::mt19937_64* rng) { return RandomScenario(rng); }, make);
}

}  // namespace beamcal

#endif  // BEAMCAL_TESTS_ACCURACY_UTIL_H_
