// The edges of one flange pose as one residual block.
#ifndef BEAMCAL_RESIDUALS_EDGE_GROUP_COST_H_
#define BEAMCAL_RESIDUALS_EDGE_GROUP_COST_H_

#include <vector>

#include "ceres/cost_function.h"
#include "ceres/loss_function.h"
#include "residuals/edge_error.h"

namespace beamcal {

// The residuals of several BeamEdgeError (or BeamEdgeLagError) of one
// flange pose, one row each in the order given: the rotation into {S}, the
// TCP relative to the sensor and the rotation's Jacobian are the same for
// all of them and are computed once; each row is then the very arithmetic of
// its edge's own Evaluate. Ceres' per-block work (validity checks, the
// quaternion manifold's product, the Jacobian writer) is then done once per
// pose rather than per edge.
//
// A robust loss stays per edge: Ceres applies a block's loss to its squared
// norm, which for a group would judge its edges together. So the group
// applies `loss` to each row itself, as Ceres does to a block of one row
// (the residual and its Jacobian row scaled by Ceres' Corrector, the cost
// rho(r^2)), and its block in the problem carries a GroupLoss that hands
// Ceres the sum of the rows' costs with no further scaling. The loss is the
// one `*loss` points to when evaluated: nullptr for none (a plain solve, or
// an evaluation without the loss, Problem::EvaluateOptions'
// apply_loss_function false).
//
// Parameters: those of the edges (rotation 4, position 3, tool offset 3,
// radius 1, and with the lag the lag 1). Nothing is owned.
class EdgeGroupCost final : public ceres::CostFunction {
 public:
  EdgeGroupCost(std::vector<const BeamEdgeError*> edges, const ceres::LossFunction* const* loss);
  EdgeGroupCost(const std::vector<const BeamEdgeLagError*>& edges,
                const ceres::LossFunction* const* loss);

  bool Evaluate(const double* const* parameters, double* residuals,
                double** jacobians) const override;

  // Twice the cost of the last evaluation: sum of rho(r_e^2) (r_e^2 without
  // the loss).
  double last_cost() const { return last_cost_; }

 private:
  void SetSizes(bool lag);

  std::vector<const BeamEdgeError*> edges_;
  std::vector<double> lag_rates_;  // Per edge with the lag; empty without.
  const ceres::LossFunction* const* loss_;
  // Read by the group's GroupLoss right after Evaluate (Ceres evaluates a
  // block's cost function and then its loss, in the same thread).
  mutable double last_cost_ = 0.0;
};

// The loss of an EdgeGroupCost's block: rho = (the group's cost, 1, 0),
// which Ceres' Corrector leaves unscaled (a factor 1).
class GroupLoss final : public ceres::LossFunction {
 public:
  explicit GroupLoss(const EdgeGroupCost* group) : group_(group) {}
  void Evaluate(double, double rho[3]) const override {
    rho[0] = group_->last_cost();
    rho[1] = 1.0;
    rho[2] = 0.0;
  }

 private:
  const EdgeGroupCost* group_;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_EDGE_GROUP_COST_H_
