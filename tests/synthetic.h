// Synthetic point sessions made directly from a truth, for estimator tests:
// general motions (random rotations about the TCP, plus TCP moves inside the
// sensor) with Gaussian noise on each located coordinate.
#ifndef BEAMCAL_TESTS_SYNTHETIC_H_
#define BEAMCAL_TESTS_SYNTHETIC_H_

#include <random>

#include "core/session.h"
#include "estimator/calibration_problem.h"
#include "sim/scenario.h"
#include "tests/test_util.h"

namespace beamcal {

struct GeneralMotionOptions {
  int poses = 12;
  double max_rotation_deg = 30.0;  // Of the flange about the TCP.
  double tcp_move_mm = 20.0;       // TCP moves inside the sensor, per axis.
  Eigen::Vector3d sigma = Eigen::Vector3d::Constant(0.01);  // Per axis of {S}; 0: noise-free.
  bool write_sigma = true;  // Put sigma into the session (sigma_tcp_xyz).
};

// The TCP of the truth's first tool in {S} at flange pose `flange`.
inline Eigen::Vector3d TrueTcpInSensor(const Scenario& s, const Pose& flange, int tool = 0) {
  return s.base_from_sensor.Inverse() * (flange * s.tools[tool].tcp_in_flange);
}

// Flange pose with rotation `rotation` that puts the TCP of tool `tool` at
// tcp_in_sensor.
inline Pose FlangeForTcp(const Scenario& s, const Eigen::Quaterniond& rotation,
                         const Eigen::Vector3d& tcp_in_sensor, int tool = 0) {
  return Pose(rotation, s.base_from_sensor * tcp_in_sensor - rotation * s.tools[tool].tcp_in_flange);
}

template <typename Rng>
Eigen::Vector3d Gaussian3(const Eigen::Vector3d& sigma, Rng* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Vector3d(sigma.x() * n(*rng), sigma.y() * n(*rng), sigma.z() * n(*rng));
}

// Observation of tool `tool` at `flange`, with noise.
template <typename Rng>
Observation PointObservation(const Scenario& s, const Pose& flange, const std::string& id,
                             const Eigen::Vector3d& sigma, Rng* rng, int tool = 0) {
  Observation o;
  o.id = id;
  o.tool = s.tools[tool].name;
  o.base_from_flange = flange;
  o.tcp_in_sensor = TrueTcpInSensor(s, flange, tool) + Gaussian3(sigma, rng);
  return o;
}

template <typename Rng>
Session MakeGeneralSession(const Scenario& s, const GeneralMotionOptions& options, Rng* rng) {
  Session session = s.SessionSkeleton();
  if (options.write_sigma && (options.sigma.array() > 0).all()) session.sensor.sigma_tcp_xyz = options.sigma;
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d start_tcp = TrueTcpInSensor(s, s.start_base_from_flange);
  for (int j = 0; j < options.poses; ++j) {
    Eigen::Quaterniond rotation = s.start_base_from_flange.rotation;
    Eigen::Vector3d tcp = start_tcp;
    if (j > 0) {
      const Eigen::Vector3d axis = Eigen::Vector3d(u(*rng), u(*rng), u(*rng)).normalized();
      const double angle = options.max_rotation_deg * kDegToRad * std::abs(u(*rng));
      rotation = Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)) * rotation;
      tcp += options.tcp_move_mm * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
    }
    session.observations.push_back(PointObservation(s, FlangeForTcp(s, rotation, tcp),
                                                    "pose-" + std::to_string(j), options.sigma, rng));
  }
  return session;
}

// The truth as estimator parameters.
inline CalibrationParameters TruthParameters(const Scenario& s) {
  CalibrationParameters p;
  p.base_from_sensor = s.base_from_sensor;
  for (const ToolTruth& t : s.tools) {
    p.tcp_in_flange.push_back(t.tcp_in_flange);
    p.radius.push_back(t.radius);
  }
  return p;
}

}  // namespace beamcal

#endif  // BEAMCAL_TESTS_SYNTHETIC_H_
