// The Create() functions and the analytic Jacobians, compiled once here rather than in every
// user.
#include <memory>

#include "ceres/autodiff_cost_function.h"
#include "ceres/dynamic_autodiff_cost_function.h"
#include "residuals/conjugate_rotation.h"
#include "residuals/edge_error.h"
#include "residuals/point_error.h"
#include "residuals/prior_error.h"
#include "residuals/shifted_point_error.h"
#include "residuals/tangent_prior_error.h"

namespace beamcal {
namespace {

// Ceres evaluates a functor that is itself a cost function through its
// Evaluate(); this one hides it, so that autodiff differentiates operator().
template <typename Functor>
class AutoDiffReference {
 public:
  explicit AutoDiffReference(Functor* functor) : functor_(functor) {}
  template <typename... Args>
  bool operator()(Args... args) const {
    return (*functor_)(args...);
  }

 private:
  std::unique_ptr<Functor> functor_;
};

}  // namespace

ceres::CostFunction* TcpPointError::Create(const Eigen::Quaterniond& flange_rotation,
                                           const Eigen::Vector3d& flange_position,
                                           const Eigen::Vector3d& tcp_in_sensor,
                                           const Eigen::Vector3d& sigma) {
  return new TcpPointError(flange_rotation, flange_position, tcp_in_sensor, sigma);
}

ceres::CostFunction* TcpPointError::CreateAutoDiff(const Eigen::Quaterniond& flange_rotation,
                                                   const Eigen::Vector3d& flange_position,
                                                   const Eigen::Vector3d& tcp_in_sensor,
                                                   const Eigen::Vector3d& sigma) {
  return new ceres::AutoDiffCostFunction<AutoDiffReference<TcpPointError>, 3, 4, 3, 3>(
      new AutoDiffReference<TcpPointError>(
          new TcpPointError(flange_rotation, flange_position, tcp_in_sensor, sigma)));
}

bool TcpPointError::Evaluate(const double* const* parameters, double* residuals,
                             double** jacobians) const {
  const ConjugateRotation rotation(parameters[0]);
  const Eigen::Map<const Eigen::Vector3d> sensor_position(parameters[1]);
  const Eigen::Map<const Eigen::Vector3d> tcp_in_flange(parameters[2]);
  const Eigen::Vector3d y = flange_rotation_ * tcp_in_flange + flange_position_ - sensor_position;
  // A full product: with W diagonal its zeros add exact zeros, so the
  // numbers are those of the diagonal whitening.
  Eigen::Map<Eigen::Vector3d>{residuals} =
      sqrt_information_ * (rotation.matrix() * y - tcp_in_sensor_);
  if (!jacobians) return true;
  using RowMajor34 = Eigen::Matrix<double, 3, 4, Eigen::RowMajor>;
  using RowMajor33 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
  if (jacobians[0]) Eigen::Map<RowMajor34>{jacobians[0]} = sqrt_information_ * rotation.Jacobian(y);
  if (jacobians[1]) Eigen::Map<RowMajor33>{jacobians[1]} = -(sqrt_information_ * rotation.matrix());
  if (jacobians[2])
    Eigen::Map<RowMajor33>{jacobians[2]} = sqrt_information_ * rotation.matrix() * flange_rotation_;
  return true;
}

ceres::CostFunction* BeamEdgeError::Create(const Eigen::Quaterniond& flange_rotation,
                                           const Eigen::Vector3d& flange_position,
                                           const SensorAxes& axes, const BeamLine& beam,
                                           double half_width, ScanAxis scan, double sigma_edge) {
  return new BeamEdgeError(flange_rotation, flange_position, axes, beam, half_width, scan,
                           sigma_edge);
}

ceres::CostFunction* BeamEdgeError::CreateAutoDiff(const Eigen::Quaterniond& flange_rotation,
                                                   const Eigen::Vector3d& flange_position,
                                                   const SensorAxes& axes, const BeamLine& beam,
                                                   double half_width, ScanAxis scan,
                                                   double sigma_edge) {
  return new ceres::AutoDiffCostFunction<AutoDiffReference<BeamEdgeError>, 1, 4, 3, 3, 1>(
      new AutoDiffReference<BeamEdgeError>(new BeamEdgeError(flange_rotation, flange_position, axes,
                                                             beam, half_width, scan, sigma_edge)));
}

double BeamEdgeError::ResidualAt(const Eigen::Vector3d& tcp_in_sensor, double radius,
                                 Eigen::RowVector3d* d_sensor, double* d_radius) const {
  const Eigen::Vector3d v = offset_from_line_ * (tcp_in_sensor - axes_position_) - line_offset_;
  const double distance = v.norm();
  const double edge_radius = radius + half_width_;
  // d|v|/dv, taken as 0 on the beam line, where |v| has no derivative (the
  // autodiff reference gives NaN there).
  const Eigen::RowVector3d unit =
      distance > 0.0 ? Eigen::RowVector3d(v.transpose() / distance) : Eigen::RowVector3d::Zero();
  Eigen::RowVector3d d_v;  // dr/dv.
  double residual;
  if (!has_scan_) {
    residual = (distance - edge_radius) * inverse_sigma_;
    d_v = inverse_sigma_ * unit;
    *d_radius = -inverse_sigma_;
  } else {
    const Eigen::Vector3d& w = scan_offset_rate_;
    const double b = v.dot(w);
    const double c = distance * distance - edge_radius * edge_radius;
    const double discriminant = b * b - w.squaredNorm() * c;
    const double gain = distance > 0.0 ? std::abs(b) / distance : 0.0;
    if (gain < kMinScanGain) {
      residual = (distance - edge_radius) * inverse_sigma_ / kMinScanGain;
      d_v = inverse_sigma_ / kMinScanGain * unit;
      *d_radius = -inverse_sigma_ / kMinScanGain;
    } else if (discriminant <= 0.0) {
      // r = (|v| - R) |v| / (sigma |b|).
      residual = (distance - edge_radius) * inverse_sigma_ / gain;
      const double sign = b > 0.0 ? 1.0 : -1.0;
      d_v = inverse_sigma_ / std::abs(b) *
            ((2.0 * distance - edge_radius) * unit -
             (distance - edge_radius) * distance * sign / std::abs(b) * w.transpose());
      *d_radius = -inverse_sigma_ / gain;
    } else {
      // r = c / (sigma (|b| + sqrt(D))).
      const double sign = b > 0.0 ? 1.0 : -1.0;
      const double root = std::sqrt(discriminant);
      const double den = std::abs(b) + root;
      const double shift = -c / (b + sign * root);
      residual = -sign * shift * inverse_sigma_;
      const Eigen::RowVector3d d_den_v =
          sign * w.transpose() + (b * w.transpose() - w.squaredNorm() * v.transpose()) / root;
      d_v = inverse_sigma_ * (2.0 * den * v.transpose() - c * d_den_v) / (den * den);
      const double d_den_radius = w.squaredNorm() * edge_radius / root;
      *d_radius = inverse_sigma_ * (-2.0 * edge_radius * den - c * d_den_radius) / (den * den);
    }
  }
  *d_sensor = d_v * offset_from_line_;
  return residual;
}

bool BeamEdgeError::Evaluate(const double* const* parameters, double* residuals,
                             double** jacobians) const {
  const ConjugateRotation rotation(parameters[0]);
  const Eigen::Vector3d y = TcpFromSensorInBase(parameters[1], parameters[2]);
  Eigen::RowVector3d d_sensor;  // dr/dc_S.
  double d_radius;              // dr/d(r + w/2).
  residuals[0] = ResidualAt(rotation.matrix() * y, parameters[3][0], &d_sensor, &d_radius);
  if (!jacobians) return true;
  if (jacobians[0]) Eigen::Map<Eigen::RowVector4d>{jacobians[0]} = d_sensor * rotation.Jacobian(y);
  if (jacobians[1]) Eigen::Map<Eigen::RowVector3d>{jacobians[1]} = -d_sensor * rotation.matrix();
  if (jacobians[2])
    Eigen::Map<Eigen::RowVector3d>{jacobians[2]} = d_sensor * rotation.matrix() * flange_rotation_;
  if (jacobians[3]) jacobians[3][0] = d_radius;
  return true;
}

bool BeamEdgeLagError::Evaluate(const double* const* parameters, double* residuals,
                                double** jacobians) const {
  // BeamEdgeError reads its four blocks and writes their four Jacobians.
  if (!edge_.Evaluate(parameters, residuals, jacobians)) return false;
  residuals[0] += lag_rate_ * parameters[4][0];
  if (jacobians && jacobians[4]) jacobians[4][0] = lag_rate_;
  return true;
}

ceres::CostFunction* BeamEdgeLagError::Create(const Eigen::Quaterniond& flange_rotation,
                                              const Eigen::Vector3d& flange_position,
                                              const SensorAxes& axes, const BeamLine& beam,
                                              double half_width, ScanAxis scan, bool blocked,
                                              double sigma_edge) {
  return new BeamEdgeLagError(flange_rotation, flange_position, axes, beam, half_width, scan,
                              blocked, sigma_edge);
}

ceres::CostFunction* BeamEdgeLagError::CreateAutoDiff(const Eigen::Quaterniond& flange_rotation,
                                                      const Eigen::Vector3d& flange_position,
                                                      const SensorAxes& axes, const BeamLine& beam,
                                                      double half_width, ScanAxis scan,
                                                      bool blocked, double sigma_edge) {
  return new ceres::AutoDiffCostFunction<AutoDiffReference<BeamEdgeLagError>, 1, 4, 3, 3, 1, 1>(
      new AutoDiffReference<BeamEdgeLagError>(new BeamEdgeLagError(
          flange_rotation, flange_position, axes, beam, half_width, scan, blocked, sigma_edge)));
}

ceres::CostFunction* SensorHeightPriorError::Create(double value, double sigma) {
  return new ceres::AutoDiffCostFunction<SensorHeightPriorError, 1, 3>(
      new SensorHeightPriorError(value, sigma));
}

ceres::CostFunction* TangentPriorError::Create(const Eigen::MatrixXd& null_space,
                                               const std::vector<std::vector<double>>& anchor,
                                               double weight) {
  auto* cost = new ceres::DynamicAutoDiffCostFunction<TangentPriorError>(
      new TangentPriorError(null_space, anchor, weight));
  for (const auto& block : anchor) cost->AddParameterBlock(static_cast<int>(block.size()));
  cost->SetNumResiduals(static_cast<int>(null_space.cols()));
  return cost;
}

ceres::CostFunction* ShiftedPointError::Create(const Pose& base_from_flange,
                                               const Eigen::Vector3d& tcp_in_sensor,
                                               const Eigen::Vector3d& sigma,
                                               const Eigen::Quaterniond& stored_rotation,
                                               int before_size, int tool_index,
                                               const Eigen::MatrixXd& sensor_basis) {
  auto* cost = new ceres::DynamicAutoDiffCostFunction<ShiftedPointError>(new ShiftedPointError(
      base_from_flange, tcp_in_sensor, sigma, stored_rotation, tool_index, sensor_basis));
  cost->AddParameterBlock(before_size);
  cost->AddParameterBlock(3);
  if (sensor_basis.cols() > 0) cost->AddParameterBlock(static_cast<int>(sensor_basis.cols()));
  cost->SetNumResiduals(3);
  return cost;
}

}  // namespace beamcal
