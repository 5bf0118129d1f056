// The robot's pose noise (and the sensor's, where the session gives none)
// estimated from the residuals: one variance component per source, by
// restricted maximum likelihood (issue 17; docs/ESTIMATION.md, "Variance
// components").
#ifndef BEAMCAL_ESTIMATOR_NOISE_COMPONENTS_H_
#define BEAMCAL_ESTIMATOR_NOISE_COMPONENTS_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"
#include "estimator/joint_estimator.h"

namespace beamcal {

// The noise of one source: its variance (mm^2, or rad^2 for the robot's
// rotation) and, where the data separate it from the others, the standard
// error of that variance.
struct NoiseComponent {
  std::string name;  // "sensor", "robot.sigma_p", "robot.sigma_rot_deg".
  double variance = 0.0;
  std::optional<double> variance_sigma;
  // False where it could not be told apart from another source and was held
  // (the robot's position at its floor, RobotNoise::kMinSigmaMm, its noise
  // then counted as the sensor's).
  bool separable = true;
  // Estimated at its floor (RobotNoise's smallest plausible value): the
  // residuals show none of it.
  bool at_floor = false;
};

struct NoiseComponentsOptions {
  int max_iterations = 100;
  // Converged when no component's sigma changes by more than this, relative.
  double tolerance = 1e-5;
  // Two sources count as one where the smallest eigenvalue of their
  // normalized information (1 - |correlation| for two) is below this.
  double separability_tolerance = 1e-6;

  Status Check() const;
};

struct NoiseComponents {
  std::vector<NoiseComponent> components;
  RobotNoise robot;                          // As estimated.
  std::optional<Eigen::Vector3d> sigma_tcp;  // Where the sensor's was estimated.
  std::optional<double> sigma_edge;
  int iterations = 0;
};

// The REML score and information of the variance components at the values
// of `robot` (the problem with the robot's noise at `variance`, solved) and
// `sensor` (the same without it: its measurements whitened by the sensor's
// noise as it stands). Sources, in order: the sensor (variance 1 is its
// sigma as it stands), the robot's position (mm^2) and rotation (rad^2).
// Fisher scoring steps by information^-1 score.
struct ComponentStep {
  Eigen::Vector3d score = Eigen::Vector3d::Zero();
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
};
StatusOr<ComponentStep> VarianceComponentStep(CalibrationProblem* robot, CalibrationProblem* sensor,
                                              const Eigen::Vector3d& variance);

// EstimateJoint with the robot's pose noise estimated from the residuals
// rather than declared: the session must not declare robot noise. With the
// sensor's sigma declared it is held; without, it is estimated too. Where
// the robot's position noise cannot be told from the sensor's (isotropic,
// every locate at its own pose), it is held at its floor and the sensor's
// carries it.
// The result is EstimateJoint's with the estimated noise declared, and says
// so in notes.noise_components.
StatusOr<CalibrationResult> EstimateJointWithNoiseComponents(
    const Session& session, const JointEstimatorOptions& options,
    const NoiseComponentsOptions& components_options = NoiseComponentsOptions(),
    NoiseComponents* components = nullptr);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_NOISE_COMPONENTS_H_
