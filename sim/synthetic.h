// Sessions made directly from the measurement model of FORMAT.md, without
// the device: the TCP at each flange pose plus Gaussian noise on each located
// coordinate. For estimator tests and benchmarks, where the locate routine
// would only add time (sim/locate.h says what noise a real locate has).
#ifndef BEAMCAL_SIM_SYNTHETIC_H_
#define BEAMCAL_SIM_SYNTHETIC_H_

#include <Eigen/Core>
#include <functional>
#include <random>
#include <string>

#include "core/session.h"
#include "sim/scenario.h"

namespace beamcal {

// General motions: random rotations of the flange about the TCP, with the
// TCP moved about inside the sensor.
struct GeneralMotionOptions {
  int poses = 12;
  double max_rotation_deg = 30.0;  // Of the flange about the TCP.
  double tcp_move_mm = 20.0;       // TCP moves inside the sensor, per axis.
  Eigen::Vector3d sigma = Eigen::Vector3d::Constant(0.01);  // Per axis of {S}; 0: noise-free.
  bool write_sigma = true;  // Put sigma into the session (sigma_tcp_xyz).
  // The robot reaches each logged pose to this noise (a left perturbation in
  // {B}, as the session field `robot`); 0: an exact robot, no draws.
  RobotNoise robot;
  bool write_robot = true;  // Put robot into the session where it is above 0.
};

// The TCP of tool `tool` of the scenario in {S} at flange pose `flange`.
Eigen::Vector3d TrueTcpInSensor(const Scenario& s, const Pose& flange, int tool = 0);

// Flange pose with rotation `rotation` that puts the TCP of tool `tool` at
// tcp_in_sensor.
Pose FlangeForTcp(const Scenario& s, const Eigen::Quaterniond& rotation,
                  const Eigen::Vector3d& tcp_in_sensor, int tool = 0);

// The observation of tool `tool` at `flange`: its TCP plus N(0, sigma) per axis.
Observation PointObservation(const Scenario& s, const Pose& flange, const std::string& id,
                             const Eigen::Vector3d& sigma, std::mt19937_64* rng, int tool = 0);

// `commanded` reached to the robot noise: (Exp(dtheta) R, p + dp), each
// component sigma times a draw of `normal` (N(0, 1); dp first, then dtheta);
// `commanded` itself, with no draw, for an exact robot.
Pose ReachedPose(const Pose& commanded, const RobotNoise& robot,
                 const std::function<double()>& normal);

// options.poses observations of the first tool: the start pose, then general
// motions from it. Each located TCP is that of the reached pose; the session
// logs the commanded one.
Session MakeGeneralSession(const Scenario& s, const GeneralMotionOptions& options,
                           std::mt19937_64* rng);

}  // namespace beamcal

#endif  // BEAMCAL_SIM_SYNTHETIC_H_
