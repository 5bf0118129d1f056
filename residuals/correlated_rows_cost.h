// Residual blocks of a group of measurements with correlated noise.
#ifndef BEAMCAL_RESIDUALS_CORRELATED_ROWS_COST_H_
#define BEAMCAL_RESIDUALS_CORRELATED_ROWS_COST_H_

#include <Eigen/Core>
#include <mutex>
#include <vector>

#include "ceres/cost_function.h"

namespace beamcal {

// Measurements that share one error (the located TCPs of one stay of the
// robot, the edges of one locate: the robot's pose error) have correlated
// residuals. Let r = (r_1, ..., r_n) be the members' residuals, each whitened
// by its own noise, with covariance Q. For a W with W Q W^T = I, w = W r is
// white: the blocks' sum of squares is r^T Q^-1 r (the likelihood of the
// group) and each member's rows w_j = sum_l W_jl r_l are N(0, I) on their
// own (the outlier test of a block stays valid). Member j's residual block
// (CorrelatedRowsCost) is w_j; its Jacobian the same combination of the
// members'.
//
// Every block of a group needs every member's residual, so the group keeps
// the members' residuals and Jacobians at the last parameter values it saw:
// the blocks of one evaluation at one point cost one evaluation of each
// member, not one per block.
class CorrelatedGroup {
 public:
  // The members (not owned), in order. Each takes a prefix of the group's
  // parameter blocks, which are the longest member's.
  explicit CorrelatedGroup(std::vector<const ceres::CostFunction*> members);

  // W: one row and one column per residual of the members, in order. A
  // problem holding the group's blocks sees it at its next evaluation.
  void SetWeights(Eigen::MatrixXd weights) { weights_ = std::move(weights); }
  const Eigen::MatrixXd& weights() const { return weights_; }
  const std::vector<int32_t>& parameter_block_sizes() const { return parameter_block_sizes_; }
  int num_residuals() const { return static_cast<int>(weights_.cols()); }
  // First row of member j.
  int Row(int j) const { return rows_[j]; }

  // Rows [row, row + count) of W r, and their Jacobians where asked.
  bool EvaluateRows(int row, int count, const double* const* parameters, double* residuals,
                    double** jacobians) const;

 private:
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  // Evaluates every member at `parameters` unless the cache holds them
  // (with Jacobians where `jacobians`). Under mutex_.
  bool Refresh(const double* const* parameters, bool jacobians) const;

  std::vector<const ceres::CostFunction*> members_;
  std::vector<int32_t> parameter_block_sizes_;
  std::vector<int> rows_;
  Eigen::MatrixXd weights_;

  mutable std::mutex mutex_;  // Ceres may evaluate blocks on several threads.
  mutable std::vector<double> cached_at_;
  mutable bool cached_jacobians_ = false;
  mutable bool cached_ = false;
  mutable Eigen::VectorXd residuals_;
  mutable std::vector<RowMajor> jacobians_;  // Per parameter block, all members' rows.
};

// Member j's rows of a CorrelatedGroup, as a residual block over the group's
// parameter blocks.
class CorrelatedRowsCost final : public ceres::CostFunction {
 public:
  CorrelatedRowsCost(const CorrelatedGroup* group, int member, int num_residuals);

  bool Evaluate(const double* const* parameters, double* residuals,
                double** jacobians) const override {
    return group_->EvaluateRows(row_, num_residuals(), parameters, residuals, jacobians);
  }

 private:
  const CorrelatedGroup* group_;
  const int row_;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_CORRELATED_ROWS_COST_H_
