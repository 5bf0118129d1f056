// Residual of one beam edge (a raw interruption transition).
#ifndef BEAMCAL_RESIDUALS_EDGE_ERROR_H_
#define BEAMCAL_RESIDUALS_EDGE_ERROR_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "ceres/sized_cost_function.h"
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
// and for the beam line through a along the unit d (beams_deg b: a = 0,
// d = (cos b, sin b, 0)) its offset from the line is v = P (c_R - a),
// P = I - d d^T, so the edge equation is |v| - (r + w/2) = 0.
//
// The noise is on the edge's position along its scan axis s (sigma_edge), not
// on the distance, so the residual is the edge's shift along the scan: how
// far from the recorded axes the model puts the edge. Along a scan of axis
// e_s in {x, y, z} the TCP in {R} moves as c_R(s) = c_R + s w_R with
// w_R = -Rz(-theta) e_s, and its offset from the line as v(s) = v + s w,
// w = w_R - (w_R . d) d. The model's edge is where |v(s)| = r + w/2 =: R:
//
//   |w|^2 s^2 + 2 b s + c = 0,   b = v . w,   c = |v|^2 - R^2,
//
// whose root nearest the recorded edge (s = 0) is, in a form that stays
// accurate for small c, s* = -c / (b + sign(b) sqrt(b^2 - |w|^2 c)). The
// residual is r = -sign(b) s* / sigma_edge: to first order
// (|v| - R) / (sigma_edge g), g = |b| / |v| = d|v|/ds, the edge-distance
// error in edge-position units, and exact to all orders in the noise.
// Where the scan runs nearly along the ball's surface (g below
// kMinScanGain, the edge position is ill-defined) or no longer reaches it
// (b^2 < |w|^2 c at the current parameters), the first-order form with g
// bounded below by kMinScanGain is used. An edge with no recorded scan axis
// is whitened in distance units (g = 1).
//
// Parameters: sensor rotation (Eigen quaternion x, y, z, w), sensor position,
// tool offset, ball radius (1; held constant unless it is estimated).
//
// Jacobians (Evaluate; operator() is the autodiff reference the tests
// compare them with), by the chain rule through v = A (c_S - q), A =
// P Rz(-theta), with dc_S/d(q, p, t) as for TcpPointError and
// R := r + w/2, u = v / |v| (0 on the line):
//
// - no scan axis, r = (|v| - R) / sigma:  dr/dv = u / sigma, dr/dR = -1 / sigma;
// - gain floor, r = (|v| - R) / (sigma g0):  both divided by g0 = kMinScanGain;
// - no root, r = (|v| - R) |v| / (sigma |b|):
//     dr/dv = ((2 |v| - R) u - (|v| - R) |v| sign(b) w / |b|) / (sigma |b|),
//     dr/dR = -|v| / (sigma |b|);
// - the root, r = -sign(b) s* / sigma = c / (sigma e), e = |b| + sqrt(D),
//   D = b^2 - |w|^2 c: from dc = 2 v.dv - 2 R dR, db = w.dv and
//   de = sign(b) db + (2 b db - |w|^2 dc) / (2 sqrt(D)),
//     dr/dv = (2 e v - c (sign(b) w + (b w - |w|^2 v) / sqrt(D))) / (sigma e^2),
//     dr/dR = (-2 R e - c |w|^2 R / sqrt(D)) / (sigma e^2).
class BeamEdgeError final : public ceres::SizedCostFunction<1, 4, 3, 3, 1> {
 public:
  static constexpr double kMinScanGain = 0.05;

  BeamEdgeError(const Eigen::Quaterniond& flange_rotation, const Eigen::Vector3d& flange_position,
                const SensorAxes& axes, const BeamLine& beam, double half_width, ScanAxis scan,
                double sigma_edge)
      : flange_rotation_(flange_rotation.toRotationMatrix()),
        flange_position_(flange_position),
        axes_position_(axes.Position()),
        offset_from_line_(OffsetFromLine(axes, beam.direction)),
        line_offset_(beam.point - beam.direction * beam.direction.dot(beam.point)),
        half_width_(half_width),
        scan_offset_rate_(offset_from_line_ * -ScanAxisInSensor(scan)),  // Declared after it.
        has_scan_(ScanAxisInSensor(scan).squaredNorm() > 0.0),
        inverse_sigma_(1.0 / sigma_edge) {}

  template <typename T>
  bool operator()(const T* const sensor_rotation_ptr, const T* const sensor_position_ptr,
                  const T* const tcp_in_flange_ptr, const T* const radius_ptr,
                  T* residual_ptr) const {
    Eigen::Map<const Eigen::Quaternion<T>> sensor_rotation(sensor_rotation_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> sensor_position(sensor_position_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> tcp_in_flange(tcp_in_flange_ptr);

    // Known quantities stay double: mixed products do not carry derivatives
    // of constants.
    const Eigen::Matrix<T, 3, 1> tcp_in_base = flange_rotation_ * tcp_in_flange + flange_position_;
    const Eigen::Matrix<T, 3, 1> tcp_in_sensor =
        sensor_rotation.conjugate() * (tcp_in_base - sensor_position);
    // v = P Rz(-theta) (c_S - q) - P a: the TCP's offset from the line.
    const Eigen::Matrix<T, 3, 1> v =
        offset_from_line_ * (tcp_in_sensor - axes_position_) - line_offset_;
    const T distance = v.norm();

    const T edge_radius = radius_ptr[0] + T(half_width_);
    if (!has_scan_) {
      residual_ptr[0] = (distance - edge_radius) * T(inverse_sigma_);
      return true;
    }
    using std::abs;
    using std::sqrt;
    // w = dv/ds along the scan.
    const Eigen::Vector3d& w = scan_offset_rate_;
    const T b = v.dot(w);
    const T c = distance * distance - edge_radius * edge_radius;
    const T discriminant = b * b - w.squaredNorm() * c;
    // distance 0 (the TCP on the line) only occurs far from any edge of a
    // ball of positive radius; the floor then takes over.
    const T gain = distance > T(0.0) ? T(abs(b) / distance) : T(0.0);
    if (gain < T(kMinScanGain) || discriminant <= T(0.0)) {
      using std::max;
      residual_ptr[0] = (distance - edge_radius) * T(inverse_sigma_) / max(gain, T(kMinScanGain));
      return true;
    }
    const T sign = b > T(0.0) ? T(1.0) : T(-1.0);
    const T shift = -c / (b + sign * sqrt(discriminant));
    residual_ptr[0] = -sign * shift * T(inverse_sigma_);
    return true;
  }

  bool Evaluate(const double* const* parameters, double* residuals,
                double** jacobians) const override;

  // The residual at the TCP in {S}, c_S = R^T y, and its derivatives by c_S
  // (dr/dc_S) and by the ball radius: Evaluate's work after the rotation,
  // which EdgeGroupCost shares between the edges of one flange pose.
  double ResidualAt(const Eigen::Vector3d& tcp_in_sensor, double radius,
                    Eigen::RowVector3d* d_sensor, double* d_radius) const;
  // y = R_F t + p_F - p, the TCP relative to the sensor in {B}.
  Eigen::Vector3d TcpFromSensorInBase(const double* sensor_position,
                                      const double* tcp_in_flange) const {
    return flange_rotation_ * Eigen::Map<const Eigen::Vector3d>(tcp_in_flange) + flange_position_ -
           Eigen::Map<const Eigen::Vector3d>(sensor_position);
  }
  const Eigen::Matrix3d& flange_rotation() const { return flange_rotation_; }
  const Eigen::Vector3d& flange_position() const { return flange_position_; }

  // The analytic cost function, and the autodiff one (the reference).
  static ceres::CostFunction* Create(const Eigen::Quaterniond& flange_rotation,
                                     const Eigen::Vector3d& flange_position, const SensorAxes& axes,
                                     const BeamLine& beam, double half_width, ScanAxis scan,
                                     double sigma_edge);
  static ceres::CostFunction* CreateAutoDiff(const Eigen::Quaterniond& flange_rotation,
                                             const Eigen::Vector3d& flange_position,
                                             const SensorAxes& axes, const BeamLine& beam,
                                             double half_width, ScanAxis scan, double sigma_edge);

  EIGEN_MAKE_ALIGNED_OPERATOR_NEW

 private:
  // (I - d d^T) Rz(-theta): from c_S - q to the TCP's offset from beam d.
  static Eigen::Matrix3d OffsetFromLine(const SensorAxes& axes, const Eigen::Vector3d& d) {
    return (Eigen::Matrix3d::Identity() - d * d.transpose()) *
           RotZ(axes.theta_deg * kDegToRad).transpose();
  }
  // The sensor axis of a scan of x, y or z; zero when the axis is unknown
  // (or theta, whose edges carry angular noise this model does not whiten).
  static Eigen::Vector3d ScanAxisInSensor(ScanAxis scan) {
    if (scan == ScanAxis::kX) return Eigen::Vector3d::UnitX();
    if (scan == ScanAxis::kY) return Eigen::Vector3d::UnitY();
    if (scan == ScanAxis::kZ) return Eigen::Vector3d::UnitZ();
    return Eigen::Vector3d::Zero();
  }

  const Eigen::Matrix3d flange_rotation_;
  const Eigen::Vector3d flange_position_;
  const Eigen::Vector3d axes_position_;
  const Eigen::Matrix3d offset_from_line_;
  const Eigen::Vector3d line_offset_;  // P a: the line's point across it.
  const double half_width_;
  // dv/ds: the offset's rate along the scan, (I - d d^T) Rz(-theta) (-e_s)
  // (moving R by +s e_s moves the TCP by -s e_s relative to it).
  const Eigen::Vector3d scan_offset_rate_;
  const bool has_scan_;
  const double inverse_sigma_;
};

// BeamEdgeError with the edge lag: a beam signal that arrives late (latency
// x scan speed = lag, mm along the scan) is latched further along the
// motion. A blocking edge then lands inside the ball, so the true edge lies
// outward of it and BeamEdgeError's residual is -lag / sigma_edge; a
// clearing edge lands outside, +lag / sigma_edge. The model adds the lag
// back with that sign. Scans in both directions separate the lag from the
// TCP (it splits each pair of opposite edges, where a TCP shift moves both);
// so do one-way scans along x and y of beams that cross at an angle (no TCP
// shift moves the x scans' edges along x and the y scans' along y alike).
// The estimator estimates it only where the data determine it. Edges of no
// linear scan (unknown axis, theta) carry no lag term.
//
// Parameters: those of BeamEdgeError, then the lag (1, mm). The lag enters
// linearly: dr/dlag = +-1 / sigma_edge, a constant.
class BeamEdgeLagError final : public ceres::SizedCostFunction<1, 4, 3, 3, 1, 1> {
 public:
  BeamEdgeLagError(const Eigen::Quaterniond& flange_rotation,
                   const Eigen::Vector3d& flange_position, const SensorAxes& axes,
                   const BeamLine& beam, double half_width, ScanAxis scan, bool blocked,
                   double sigma_edge)
      : edge_(flange_rotation, flange_position, axes, beam, half_width, scan, sigma_edge),
        lag_rate_(scan == ScanAxis::kX || scan == ScanAxis::kY || scan == ScanAxis::kZ
                      ? (blocked ? 1.0 : -1.0) / sigma_edge
                      : 0.0) {}

  template <typename T>
  bool operator()(const T* const sensor_rotation_ptr, const T* const sensor_position_ptr,
                  const T* const tcp_in_flange_ptr, const T* const radius_ptr,
                  const T* const lag_ptr, T* residual_ptr) const {
    if (!edge_(sensor_rotation_ptr, sensor_position_ptr, tcp_in_flange_ptr, radius_ptr,
               residual_ptr))
      return false;
    residual_ptr[0] += T(lag_rate_) * lag_ptr[0];
    return true;
  }

  bool Evaluate(const double* const* parameters, double* residuals,
                double** jacobians) const override;

  // The analytic cost function, and the autodiff one (the reference).
  static ceres::CostFunction* Create(const Eigen::Quaterniond& flange_rotation,
                                     const Eigen::Vector3d& flange_position, const SensorAxes& axes,
                                     const BeamLine& beam, double half_width, ScanAxis scan,
                                     bool blocked, double sigma_edge);
  static ceres::CostFunction* CreateAutoDiff(const Eigen::Quaterniond& flange_rotation,
                                             const Eigen::Vector3d& flange_position,
                                             const SensorAxes& axes, const BeamLine& beam,
                                             double half_width, ScanAxis scan, bool blocked,
                                             double sigma_edge);

  // The edge without the lag, and d residual / d lag.
  const BeamEdgeError& edge() const { return edge_; }
  double lag_rate() const { return lag_rate_; }

  EIGEN_MAKE_ALIGNED_OPERATOR_NEW

 private:
  const BeamEdgeError edge_;
  const double lag_rate_;  // d residual / d lag: +-1 / sigma_edge, 0 without a linear scan.
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_EDGE_ERROR_H_
