#include "estimator/tool_check_noise.h"

#include <Eigen/Cholesky>

#include "estimator/calibration_problem.h"

namespace beamcal {

Eigen::MatrixXd StayCovariance(const Eigen::Vector3d& sigma_tcp, const RobotNoise& robot,
                               const Eigen::Matrix3d& sensor_rotation,
                               const Eigen::Matrix3d& flange_rotation,
                               const Eigen::Vector3d& tcp_in_flange, int count) {
  const Eigen::Matrix3d shared =
      RobotNoiseCovariance(robot, sensor_rotation, flange_rotation, tcp_in_flange);
  Eigen::MatrixXd q(3 * count, 3 * count);
  for (int i = 0; i < count; ++i)
    for (int j = 0; j < count; ++j) q.block<3, 3>(3 * i, 3 * j) = shared;
  for (int i = 0; i < count; ++i) q.block<3, 3>(3 * i, 3 * i).diagonal() += sigma_tcp.cwiseAbs2();
  return q;
}

Eigen::MatrixXd StayWhitening(const Eigen::MatrixXd& covariance) {
  const Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (covariance + covariance.transpose()));
  const Eigen::Index n = covariance.rows();
  return llt.matrixL().solve(Eigen::MatrixXd::Identity(n, n));
}

WhitenedStayCost::WhitenedStayCost(std::vector<std::unique_ptr<ceres::CostFunction>> members,
                                   const Eigen::MatrixXd* weights)
    : members_(std::move(members)), weights_(weights) {
  *mutable_parameter_block_sizes() = members_.front()->parameter_block_sizes();
  int rows = 0;
  for (const auto& m : members_) rows += m->num_residuals();
  set_num_residuals(rows);
}

bool WhitenedStayCost::Evaluate(const double* const* parameters, double* residuals,
                                double** jacobians) const {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const std::vector<int32_t>& sizes = parameter_block_sizes();
  const int rows = num_residuals();
  Eigen::VectorXd r(rows);
  std::vector<RowMajor> j(sizes.size());
  for (size_t b = 0; b < sizes.size(); ++b)
    if (jacobians && jacobians[b]) j[b].resize(rows, sizes[b]);
  int row = 0;
  for (const auto& m : members_) {
    const int n = m->num_residuals();
    std::vector<RowMajor> mj(sizes.size());
    std::vector<double*> mjp(sizes.size(), nullptr);
    for (size_t b = 0; b < sizes.size(); ++b) {
      if (!jacobians || !jacobians[b]) continue;
      mj[b].resize(n, sizes[b]);
      mjp[b] = mj[b].data();
    }
    if (!m->Evaluate(parameters, r.data() + row, jacobians ? mjp.data() : nullptr)) return false;
    for (size_t b = 0; b < sizes.size(); ++b)
      if (mjp[b]) j[b].middleRows(row, n) = mj[b];
    row += n;
  }
  const Eigen::MatrixXd& w = *weights_;
  Eigen::Map<Eigen::VectorXd>(residuals, rows) = w * r;
  for (size_t b = 0; b < sizes.size(); ++b)
    if (jacobians && jacobians[b]) Eigen::Map<RowMajor>(jacobians[b], rows, sizes[b]) = w * j[b];
  return true;
}

}  // namespace beamcal
