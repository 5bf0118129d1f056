// Residual of one latched beam edge of a fixed-beam unit: the robot moves the
// tool through the beam and the controller latches the flange pose at the
// transition (FORMAT.md, "Fixed-beam sensors").
#ifndef BEAMCAL_RESIDUALS_LATCHED_EDGE_ERROR_H_
#define BEAMCAL_RESIDUALS_LATCHED_EDGE_ERROR_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "ceres/autodiff_cost_function.h"
#include "core/geometry.h"
#include "core/session.h"

namespace beamcal {

// At an edge the beam's centre line touches the tool, a capsule of radius r:
// a ball at the TCP c on a shank along the segment from c to the flange
// origin f. With the beam line through a along the unit d in {R}, and
// P = I - d d^T, the segment seen along the beam is P (c_R - a) + lambda
// P (f_R - c_R), lambda in [0, 1]; the closest point to the line has
//
//   lambda* = clamp(-(P (c_R - a)) . (P e) / |P e|^2, 0, 1),  e = f_R - c_R,
//
// and v = P (c_R - a) + lambda* P e is the tool axis' offset from the line;
// the edge equation is |v| - (r + w/2) = 0 (w the beam width). lambda* = 0
// is the ball alone, the actuated sensor's model (BeamEdgeError). Here
//
//   c_R = Rz(-theta) (R^T (R_F t + p_F' - p) - q),  f_R = Rz(-theta) (R^T (p_F' - p) - q),
//
// at the edge's own flange pose (R_F, p_F) and sensor axes q (0 on a sensor
// without axes), with the latched position corrected for the latency tau:
// the latch comes late, p_F' = p_F - v_F tau (v_F the flange velocity in {B},
// mm/s; tau in ms, / 1000).
//
// The noise is the latched position's along the path (sigma_edge, mm), so the
// residual is the edge's shift along it: moving the tool by s along the unit
// path direction u = v_F / |v_F| moves the segment seen along the beam by
// s g_v, g_v = P Rz(-theta) R^T u, and its distance by s g, g = (v / |v|) .
// g_v (the closest point's own motion does not change the distance to first
// order). The residual is (|v| - (r + w/2)) / (sigma g): the edge's shift to
// first order, whose second-order term sigma^2 / r is far below sigma. Where
// the path runs nearly along the tool's surface (g below kMinPathGain) the
// gain is bounded by it; an edge without a velocity is whitened in distance
// units (g = 1). tau enters through p_F': dr/dtau = -|v_F| g / (1000 sigma g),
// the path shift of the latency.
//
// Parameters: sensor rotation (Eigen quaternion x, y, z, w), sensor position,
// tool offset, ball radius (1), latency (1, ms). Autodiff (the shape of
// Ceres' pose_graph_3d_error_term.h).
class LatchedEdgeError {
 public:
  static constexpr double kMinPathGain = 0.05;

  LatchedEdgeError(const Pose& base_from_flange, const Eigen::Vector3d& flange_velocity,
                   const SensorAxes& axes, const BeamLine& beam, double half_width,
                   double sigma_edge)
      : flange_rotation_(base_from_flange.rotation.toRotationMatrix()),
        flange_position_(base_from_flange.translation),
        flange_velocity_(flange_velocity),
        path_(flange_velocity.norm() > 0.0 ? Eigen::Vector3d(flange_velocity.normalized())
                                           : Eigen::Vector3d::Zero()),
        axes_position_(axes.Position()),
        beam_from_sensor_(RotZ(axes.theta_deg * kDegToRad).transpose()),
        across_beam_(Eigen::Matrix3d::Identity() - beam.direction * beam.direction.transpose()),
        beam_point_(beam.point),
        half_width_(half_width),
        inverse_sigma_(1.0 / sigma_edge) {}

  template <typename T>
  bool operator()(const T* const sensor_rotation_ptr, const T* const sensor_position_ptr,
                  const T* const tcp_in_flange_ptr, const T* const radius_ptr,
                  const T* const latency_ms_ptr, T* residual_ptr) const {
    using Vector3T = Eigen::Matrix<T, 3, 1>;
    Eigen::Map<const Eigen::Quaternion<T>> sensor_rotation(sensor_rotation_ptr);
    Eigen::Map<const Vector3T> sensor_position(sensor_position_ptr);
    Eigen::Map<const Vector3T> tcp_in_flange(tcp_in_flange_ptr);

    const Vector3T flange_in_base =
        flange_position_ - flange_velocity_ * (latency_ms_ptr[0] * 1e-3);
    const Vector3T tcp_in_base = flange_rotation_ * tcp_in_flange + flange_in_base;
    const Eigen::Quaternion<T> sensor_from_base = sensor_rotation.conjugate();
    const Vector3T tcp_in_beam =
        beam_from_sensor_ * (sensor_from_base * (tcp_in_base - sensor_position) - axes_position_);
    const Vector3T flange_in_beam =
        beam_from_sensor_ *
        (sensor_from_base * (flange_in_base - sensor_position) - axes_position_);

    // The tool's axis seen along the beam, and its point closest to the line.
    const Vector3T tip = across_beam_ * (tcp_in_beam - beam_point_);
    const Vector3T shank = across_beam_ * (flange_in_beam - tcp_in_beam);
    const T shank_sq = shank.squaredNorm();
    T lambda(0.0);
    if (shank_sq > T(0.0)) {
      using std::max;
      using std::min;
      lambda = min(T(1.0), max(T(0.0), -tip.dot(shank) / shank_sq));
    }
    const Vector3T v = tip + lambda * shank;
    // On the line (v = 0, far from any edge of a tool of positive radius) the
    // norm has no derivative (NaN in autodiff): the distance is taken there
    // without one.
    using std::sqrt;
    const T distance_sq = v.squaredNorm();
    const T distance = distance_sq > T(0.0) ? T(sqrt(distance_sq)) : T(0.0);
    const T miss = distance - (radius_ptr[0] + T(half_width_));
    if (path_.squaredNorm() == 0.0) {
      residual_ptr[0] = miss * T(inverse_sigma_);
      return true;
    }
    // The distance's rate along the path.
    const Vector3T path_across =
        across_beam_ * (beam_from_sensor_ * (sensor_from_base * path_.cast<T>()));
    using std::abs;
    using std::max;
    const T gain = distance > T(0.0) ? T(abs(v.dot(path_across)) / distance) : T(0.0);
    residual_ptr[0] = miss * T(inverse_sigma_) / max(gain, T(kMinPathGain));
    return true;
  }

  static ceres::CostFunction* Create(const Pose& base_from_flange,
                                     const Eigen::Vector3d& flange_velocity, const SensorAxes& axes,
                                     const BeamLine& beam, double half_width, double sigma_edge) {
    return new ceres::AutoDiffCostFunction<LatchedEdgeError, 1, 4, 3, 3, 1, 1>(new LatchedEdgeError(
        base_from_flange, flange_velocity, axes, beam, half_width, sigma_edge));
  }

  EIGEN_MAKE_ALIGNED_OPERATOR_NEW

 private:
  const Eigen::Matrix3d flange_rotation_;
  const Eigen::Vector3d flange_position_;  // Latched.
  const Eigen::Vector3d flange_velocity_;  // mm/s in {B}; 0 when not given.
  const Eigen::Vector3d path_;             // Its unit direction; 0 without.
  const Eigen::Vector3d axes_position_;
  const Eigen::Matrix3d beam_from_sensor_;  // Rz(-theta).
  const Eigen::Matrix3d across_beam_;       // I - d d^T.
  const Eigen::Vector3d beam_point_;
  const double half_width_;
  const double inverse_sigma_;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_LATCHED_EDGE_ERROR_H_
