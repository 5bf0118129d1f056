// What the planner knows between steps: a MAP estimate of the unknowns with
// a planning prior (so every direction has a finite covariance, even before
// the motions determine it), TCP predictions with their uncertainty, and the
// information a located TCP at a candidate pose would add.
#ifndef BEAMCAL_MOTIONS_PLANNING_MODEL_H_
#define BEAMCAL_MOTIONS_PLANNING_MODEL_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/option_check.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"

namespace beamcal {

// The planner's knowledge before the first locate. Its only use is to keep
// predictions finite (and large) while the motions do not yet determine the
// unknowns; it never enters a reported estimate.
struct PlanningPrior {
  // Tool offset in {F}: the paper's tools (150-450 mm leaning up to 45 deg)
  // lie within about 250 mm of (0, 0, 300).
  Eigen::Vector3d tool_offset = Eigen::Vector3d(0.0, 0.0, 300.0);
  double tool_sigma_mm = 250.0;
  // Sensor orientation: mounted roughly level (tilt about x_B, y_B), any yaw
  // (about z_B).
  double tilt_sigma_deg = 5.0;
  double yaw_sigma_deg = 180.0;
  double position_sigma_mm = 1000.0;

  Status Check() const {
    return OptionCheck("PlanningPrior")
        .Greater("tool_sigma_mm", tool_sigma_mm, 0.0)
        .Greater("tilt_sigma_deg", tilt_sigma_deg, 0.0)
        .Greater("yaw_sigma_deg", yaw_sigma_deg, 0.0)
        .Greater("position_sigma_mm", position_sigma_mm, 0.0);
  }
};

// The smallest noise level of a located TCP the planner plans for, mm. Below
// it the data's information (1 / sigma^2) spans more decades beside the
// prior's (1 / (250 mm)^2) than double arithmetic holds: at 3.5e-7 mm the
// predicted height was lost and the locate missed the TCP. At this level any
// target precision is reached once every unknown is determined, so a
// noise-free run plans the fewest poses and locates.
constexpr double kMinPlanningSigmaMm = 1e-4;

class PlanningModel {
 public:
  // `skeleton` gives the sensor (with sigma_tcp or sigma_tcp_xyz; 0 for
  // exact locates) and tools.
  PlanningModel(const Session& skeleton, const PlanningPrior& prior);

  // Re-estimates from the observations of `session` (same sensor and tools
  // as the skeleton), starting from the current estimate.
  Status Update(const Session& session);

  const CalibrationParameters& estimate() const { return estimate_; }
  // Information of the data alone and with the prior, tangent coordinates of
  // CalibrationProblem (rotation tangent = half angle; every tool's offset).
  const Eigen::MatrixXd& data_information() const { return data_information_; }
  Eigen::MatrixXd PosteriorInformation() const { return data_information_ + prior_information_; }
  // Its inverse, kept from the last update: the planner asks for it for
  // every candidate pose.
  const Eigen::MatrixXd& PosteriorCovariance() const { return posterior_covariance_; }
  int num_tangent() const { return 6 + 3 * static_cast<int>(unknown_tools_.size()); }
  // Index of the first tangent coordinate of session tool `tool`'s offset,
  // -1 for a reference tool.
  int OffsetIndex(int tool) const;

  // The TCP of tool `tool` in {S} at `flange` (estimate) and its posterior
  // covariance.
  Eigen::Vector3d PredictTcp(const Pose& flange, int tool) const;
  Eigen::Matrix3d TcpCovariance(const Pose& flange, int tool) const;
  // The noise of the mean of `locates` located TCPs of tool `tool` at one
  // reached `flange` pose, in {S}: the sensor's, over `locates`, plus the
  // robot's (RobotNoiseCovariance at the estimate), which repeated locates
  // at one pose do not average.
  Eigen::Matrix3d NoiseCovariance(const Pose& flange, int tool, int locates = 1) const;
  // J^T C^-1 J that `locates` located TCPs of tool `tool` at `flange` would
  // add (C = NoiseCovariance). Rotation noise acts across the tool, so a
  // long tool gains less from poses where that direction is the one that
  // determines the unknowns: the planner's choice follows this.
  Eigen::MatrixXd InformationOf(const Pose& flange, int tool, int locates = 1) const;

  const Eigen::Vector3d& sigma_tcp() const { return sigma_tcp_; }
  // Whether a pure translation has fixed the sensor's yaw (InitializeYaw);
  // before it, predictions of horizontal TCP moves are not linear.
  bool yaw_known() const { return yaw_known_; }

 private:
  // The sensor's yaw from the first pure translation with a horizontal part,
  // assuming a level sensor: sets the estimate and the prior's mean, so that
  // the solver starts in the right basin (a single translation leaves the
  // rotation about it to the prior).
  void InitializeYaw(const Session& session);
  // The sensor position that puts the located TCP of `o` where the estimate
  // of its tool and the sensor rotation place it.
  Eigen::Vector3d SensorPositionFrom(const Session& session, const Observation& o) const;
  // d tcp_S / d tangent at `flange` (3 x num_tangent), unwhitened.
  Eigen::MatrixXd TcpJacobian(const Pose& flange, int tool) const;
  void UpdatePosteriorCovariance();

  Session skeleton_;
  Eigen::Vector3d sigma_tcp_;
  std::vector<int> unknown_tools_;  // Session tool indices with unknown offsets.
  CalibrationParameters estimate_;
  CalibrationParameters prior_mean_;
  Eigen::MatrixXd prior_directions_;  // N of the tangent prior (diagonal, 1 / sigma).
  Eigen::MatrixXd prior_information_;
  Eigen::MatrixXd data_information_;
  Eigen::MatrixXd posterior_covariance_;
  bool started_ = false;
  bool yaw_known_ = false;
};

// p95 of |e| for e ~ N(0, covariance) (3x3), from a fixed set of samples
// (deterministic).
double NormQuantile95(const Eigen::Matrix3d& covariance);

}  // namespace beamcal

#endif  // BEAMCAL_MOTIONS_PLANNING_MODEL_H_
