// Residual of one beam edge (a raw interruption transition).
#ifndef BEAMCAL_RESIDUALS_EDGE_ERROR_H_
#define BEAMCAL_RESIDUALS_EDGE_ERROR_H_

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "ceres/cost_function.h"
#include "core/geometry.h"
#include "core/session.h"

namespace beamcal {

// At an edge the beam's centre line touches the ball: the distance from the
// TCP to the line equals the radius r plus half the beam width w (FORMAT.md).
// With the TCP in {S}, c_S = R^T (R_F t + p_F - p), and the sensor axes
// q = (x, y, z, theta) of the edge, the TCP in the beam frame {R} is
//
//   c_R = Rz(-theta) (c_S - (x, y, z)),
//
// and for beam direction d = (cos b, sin b, 0) its offset from the line is
// v = c_R - (c_R . d) d, so the edge equation is |v| - (r + w/2) = 0.
//
// The noise is on the edge's position along its scan axis s (sigma_edge), not
// on the distance. To first order a shift ds of the edge changes the
// distance by g ds with g = d|v|/ds = (v / |v|) . dc_R/ds, where
// dc_R/ds = -Rz(-theta) e_s for a scan of axis s in {x, y, z}. Whitening by
// the scan direction therefore gives the residual in edge-position units:
//
//   r = (|v| - r - w/2) / (sigma_edge |g|),
//
// i.e. how far along its scan the edge should have been. |g| is bounded
// below by kMinScanGain, so that a scan nearly tangent to the ball (where the
// edge position is ill-defined) cannot dominate. An edge with no recorded
// scan axis is whitened in distance units (|g| = 1).
//
// Parameters: sensor rotation (Eigen quaternion x, y, z, w), sensor position,
// tool offset, ball radius (1; held constant unless it is estimated).
class BeamEdgeError {
 public:
  static constexpr double kMinScanGain = 0.05;

  BeamEdgeError(const Eigen::Quaterniond& flange_rotation, const Eigen::Vector3d& flange_position,
                const SensorAxes& axes, double beam_deg, double half_width, ScanAxis scan,
                double sigma_edge)
      : flange_rotation_(flange_rotation),
        flange_position_(flange_position),
        axes_position_(axes.Position()),
        sensor_from_beam_rotation_(RotZ(axes.theta_deg * kDegToRad)),
        beam_direction_(std::cos(beam_deg * kDegToRad), std::sin(beam_deg * kDegToRad), 0.0),
        half_width_(half_width),
        scan_direction_in_beam_(ScanDirectionInBeam(axes, scan)),
        inverse_sigma_(1.0 / sigma_edge) {}

  template <typename T>
  bool operator()(const T* const sensor_rotation_ptr, const T* const sensor_position_ptr,
                  const T* const tcp_in_flange_ptr, const T* const radius_ptr,
                  T* residual_ptr) const {
    Eigen::Map<const Eigen::Quaternion<T>> sensor_rotation(sensor_rotation_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> sensor_position(sensor_position_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> tcp_in_flange(tcp_in_flange_ptr);

    const Eigen::Matrix<T, 3, 1> tcp_in_base =
        flange_rotation_.cast<T>() * tcp_in_flange + flange_position_.cast<T>();
    const Eigen::Matrix<T, 3, 1> tcp_in_sensor =
        sensor_rotation.conjugate() * (tcp_in_base - sensor_position);
    const Eigen::Matrix<T, 3, 1> tcp_in_beam =
        sensor_from_beam_rotation_.transpose().cast<T>() * (tcp_in_sensor - axes_position_.cast<T>());
    const Eigen::Matrix<T, 3, 1> d = beam_direction_.cast<T>();
    const Eigen::Matrix<T, 3, 1> v = tcp_in_beam - tcp_in_beam.dot(d) * d;
    const T distance = v.norm();

    // |g| = |v . dc_R/ds| / |v|; the scan direction is stored negated already.
    T gain = T(1.0);
    if (scan_direction_in_beam_.squaredNorm() > 0.0) {
      using std::abs;
      using std::max;
      gain = max(abs(v.dot(scan_direction_in_beam_.cast<T>())) / distance, T(kMinScanGain));
    }
    residual_ptr[0] = (distance - radius_ptr[0] - T(half_width_)) * T(inverse_sigma_) / gain;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Quaterniond& flange_rotation,
                                     const Eigen::Vector3d& flange_position, const SensorAxes& axes,
                                     double beam_deg, double half_width, ScanAxis scan,
                                     double sigma_edge);

  EIGEN_MAKE_ALIGNED_OPERATOR_NEW

 private:
  // dc_R/ds for a scan of one axis of {S}; zero when the axis is unknown (or
  // theta, whose edges carry angular noise this model does not whiten).
  static Eigen::Vector3d ScanDirectionInBeam(const SensorAxes& axes, ScanAxis scan) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    if (scan == ScanAxis::kX) e = Eigen::Vector3d::UnitX();
    if (scan == ScanAxis::kY) e = Eigen::Vector3d::UnitY();
    if (scan == ScanAxis::kZ) e = Eigen::Vector3d::UnitZ();
    return -(RotZ(axes.theta_deg * kDegToRad).transpose() * e);
  }

  const Eigen::Quaterniond flange_rotation_;
  const Eigen::Vector3d flange_position_;
  const Eigen::Vector3d axes_position_;
  const Eigen::Matrix3d sensor_from_beam_rotation_;
  const Eigen::Vector3d beam_direction_;
  const double half_width_;
  const Eigen::Vector3d scan_direction_in_beam_;
  const double inverse_sigma_;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_EDGE_ERROR_H_
