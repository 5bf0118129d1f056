#include "residuals/edge_group_cost.h"

#include <cmath>

#include "glog/logging.h"
#include "residuals/conjugate_rotation.h"

namespace beamcal {

EdgeGroupCost::EdgeGroupCost(std::vector<const BeamEdgeError*> edges,
                             const ceres::LossFunction* const* loss)
    : edges_(std::move(edges)), loss_(loss) {
  SetSizes(false);
}

EdgeGroupCost::EdgeGroupCost(const std::vector<const BeamEdgeLagError*>& edges,
                             const ceres::LossFunction* const* loss)
    : loss_(loss) {
  for (const BeamEdgeLagError* edge : edges) {
    edges_.push_back(&edge->edge());
    lag_rates_.push_back(edge->lag_rate());
  }
  SetSizes(true);
}

void EdgeGroupCost::SetSizes(bool lag) {
  CHECK(!edges_.empty());
  // One flange pose: the shared y below is every edge's own.
  for (const BeamEdgeError* edge : edges_)
    CHECK(edge->flange_rotation() == edges_[0]->flange_rotation() &&
          edge->flange_position() == edges_[0]->flange_position());
  set_num_residuals(static_cast<int>(edges_.size()));
  *mutable_parameter_block_sizes() = {4, 3, 3, 1};
  if (lag) mutable_parameter_block_sizes()->push_back(1);
}

bool EdgeGroupCost::Evaluate(const double* const* parameters, double* residuals,
                             double** jacobians) const {
  const ConjugateRotation rotation(parameters[0]);
  const Eigen::Vector3d y = edges_[0]->TcpFromSensorInBase(parameters[1], parameters[2]);
  const Eigen::Vector3d tcp_in_sensor = rotation.matrix() * y;
  const bool lag = !lag_rates_.empty();
  const ceres::LossFunction* loss = *loss_;
  const int num_blocks = lag ? 5 : 4;
  const int sizes[5] = {4, 3, 3, 1, 1};
  // As BeamEdgeError::Evaluate, row by row: d_sensor times the same 3 x 4
  // rotation Jacobian and the same matrices.
  const Eigen::Matrix<double, 3, 4> d_rotation =
      jacobians && jacobians[0] ? rotation.Jacobian(y) : Eigen::Matrix<double, 3, 4>::Zero();
  const Eigen::Matrix3d& flange_rotation = edges_[0]->flange_rotation();
  double cost = 0.0;
  for (size_t e = 0; e < edges_.size(); ++e) {
    Eigen::RowVector3d d_sensor;
    double d_radius;
    residuals[e] = edges_[e]->ResidualAt(tcp_in_sensor, parameters[3][0], &d_sensor, &d_radius);
    if (lag) residuals[e] += lag_rates_[e] * parameters[4][0];
    if (jacobians) {
      if (jacobians[0])
        Eigen::Map<Eigen::RowVector4d>{jacobians[0] + 4 * e} = d_sensor * d_rotation;
      if (jacobians[1])
        Eigen::Map<Eigen::RowVector3d>{jacobians[1] + 3 * e} = -d_sensor * rotation.matrix();
      if (jacobians[2])
        Eigen::Map<Eigen::RowVector3d>{jacobians[2] + 3 * e} =
            d_sensor * rotation.matrix() * flange_rotation;
      if (jacobians[3]) jacobians[3][e] = d_radius;
      if (lag && jacobians[4]) jacobians[4][e] = lag_rates_[e];
    }
    const double sq = residuals[e] * residuals[e];
    if (!loss) {
      cost += sq;
      continue;
    }
    // Ceres' Corrector for a block of one row: with rho'' <= 0 (Huber,
    // Cauchy) the row scaled by sqrt(rho'); else the Triggs correction, which
    // for one row scales the residual by sqrt(rho') / (1 - alpha) and the
    // Jacobian by sqrt(rho') (1 - alpha).
    double rho[3];
    loss->Evaluate(sq, rho);
    cost += rho[0];
    const double sqrt_rho1 = std::sqrt(rho[1]);
    double residual_scaling = sqrt_rho1, jacobian_scaling = sqrt_rho1;
    if (sq != 0.0 && rho[2] > 0.0) {
      const double alpha = 1.0 - std::sqrt(1.0 + 2.0 * sq * rho[2] / rho[1]);
      residual_scaling = sqrt_rho1 / (1.0 - alpha);
      jacobian_scaling = sqrt_rho1 * (1.0 - alpha);
    }
    residuals[e] *= residual_scaling;
    if (!jacobians) continue;
    for (int k = 0; k < num_blocks; ++k)
      if (jacobians[k])
        for (int c = 0; c < sizes[k]; ++c) jacobians[k][sizes[k] * e + c] *= jacobian_scaling;
  }
  last_cost_ = cost;
  return true;
}

}  // namespace beamcal
