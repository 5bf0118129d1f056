#include "sim/synthetic.h"

#include <cmath>

namespace beamcal {

Eigen::Vector3d TrueTcpInSensor(const Scenario& s, const Pose& flange, int tool) {
  return s.base_from_sensor.Inverse() * (flange * s.tools[tool].tcp_in_flange);
}

Pose FlangeForTcp(const Scenario& s, const Eigen::Quaterniond& rotation,
                  const Eigen::Vector3d& tcp_in_sensor, int tool) {
  return FlangeForTcp(s.base_from_sensor, rotation, s.tools[tool].tcp_in_flange, tcp_in_sensor);
}

Observation PointObservation(const Scenario& s, const Pose& flange, const std::string& id,
                             const Eigen::Vector3d& sigma, std::mt19937_64* rng, int tool) {
  std::normal_distribution<double> n(0.0, 1.0);
  Observation o;
  o.id = id;
  o.tool = s.tools[tool].name;
  o.base_from_flange = flange;
  o.tcp_in_sensor = TrueTcpInSensor(s, flange, tool);
  for (int i = 0; i < 3; ++i) (*o.tcp_in_sensor)(i) += sigma(i) * n(*rng);
  return o;
}

Pose ReachedPose(const Pose& commanded, const RobotNoise& robot,
                 const std::function<double()>& normal) {
  if (robot.IsZero()) return commanded;
  Eigen::Vector3d dp, dtheta;
  for (int i = 0; i < 3; ++i) dp[i] = robot.sigma_p * normal();
  for (int i = 0; i < 3; ++i) dtheta[i] = robot.sigma_rot_deg * kDegToRad * normal();
  return Pose(Eigen::Quaterniond(ExpSO3(dtheta) * commanded.RotationMatrix()),
              commanded.translation + dp);
}

Session MakeGeneralSession(const Scenario& s, const GeneralMotionOptions& options,
                           std::mt19937_64* rng) {
  Session session = s.SessionSkeleton();
  if (options.write_sigma && (options.sigma.array() > 0).all())
    session.sensor.sigma_tcp_xyz = options.sigma;
  if (options.write_robot && !options.robot.IsZero()) session.robot = options.robot;
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d start_tcp = TrueTcpInSensor(s, s.start_base_from_flange);
  session.observations.reserve(options.poses);
  for (int j = 0; j < options.poses; ++j) {
    Eigen::Quaterniond rotation = s.start_base_from_flange.rotation;
    Eigen::Vector3d tcp = start_tcp;
    if (j > 0) {
      const Eigen::Vector3d axis = Eigen::Vector3d(u(*rng), u(*rng), u(*rng)).normalized();
      const double angle = options.max_rotation_deg * kDegToRad * std::abs(u(*rng));
      rotation = Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)) * rotation;
      tcp += options.tcp_move_mm * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
    }
    const Pose commanded = FlangeForTcp(s, rotation, tcp);
    std::normal_distribution<double> n(0.0, 1.0);
    const Pose reached = ReachedPose(commanded, options.robot, [&] { return n(*rng); });
    Observation o = PointObservation(s, reached, "pose-" + std::to_string(j), options.sigma, rng);
    o.base_from_flange = commanded;
    session.observations.push_back(std::move(o));
  }
  return session;
}

}  // namespace beamcal
