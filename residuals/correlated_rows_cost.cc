#include "residuals/correlated_rows_cost.h"

#include <algorithm>
#include <utility>

#include "glog/logging.h"

namespace beamcal {

CorrelatedGroup::CorrelatedGroup(std::vector<const ceres::CostFunction*> members)
    : members_(std::move(members)) {
  CHECK(!members_.empty());
  int rows = 0;
  for (const ceres::CostFunction* m : members_) {
    if (m->parameter_block_sizes().size() > parameter_block_sizes_.size())
      parameter_block_sizes_ = m->parameter_block_sizes();
    rows_.push_back(rows);
    rows += m->num_residuals();
  }
  for (const ceres::CostFunction* m : members_) {
    const std::vector<int32_t>& sizes = m->parameter_block_sizes();
    CHECK(std::equal(sizes.begin(), sizes.end(), parameter_block_sizes_.begin()))
        << "a member's parameter blocks are not a prefix of the group's";
  }
  weights_ = Eigen::MatrixXd::Identity(rows, rows);
  residuals_.resize(rows);
  for (int32_t size : parameter_block_sizes_) jacobians_.emplace_back(rows, size);
}

bool CorrelatedGroup::Refresh(const double* const* parameters, bool jacobians) const {
  std::vector<double> at;
  for (size_t b = 0; b < parameter_block_sizes_.size(); ++b)
    at.insert(at.end(), parameters[b], parameters[b] + parameter_block_sizes_[b]);
  if (cached_ && at == cached_at_ && (cached_jacobians_ || !jacobians)) return true;
  cached_ = false;
  std::vector<double*> member_jacobians(parameter_block_sizes_.size(), nullptr);
  for (size_t j = 0; j < members_.size(); ++j) {
    const ceres::CostFunction* m = members_[j];
    const int d = m->num_residuals();
    const size_t num_blocks = m->parameter_block_sizes().size();
    std::vector<RowMajor> block_jacobians(num_blocks);
    for (size_t b = 0; b < num_blocks && jacobians; ++b) {
      block_jacobians[b].resize(d, parameter_block_sizes_[b]);
      member_jacobians[b] = block_jacobians[b].data();
    }
    if (!m->Evaluate(parameters, residuals_.data() + rows_[j],
                     jacobians ? member_jacobians.data() : nullptr))
      return false;
    if (!jacobians) continue;
    for (size_t b = 0; b < parameter_block_sizes_.size(); ++b)
      jacobians_[b].middleRows(rows_[j], d) =
          b < num_blocks ? block_jacobians[b] : RowMajor::Zero(d, parameter_block_sizes_[b]);
  }
  cached_at_ = std::move(at);
  cached_jacobians_ = jacobians;
  cached_ = true;
  return true;
}

bool CorrelatedGroup::EvaluateRows(int row, int count, const double* const* parameters,
                                   double* residuals, double** jacobians) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!Refresh(parameters, jacobians != nullptr)) return false;
  const auto w = weights_.middleRows(row, count);
  Eigen::Map<Eigen::VectorXd>(residuals, count) = w * residuals_;
  if (!jacobians) return true;
  for (size_t b = 0; b < parameter_block_sizes_.size(); ++b)
    if (jacobians[b])
      Eigen::Map<RowMajor>(jacobians[b], count, parameter_block_sizes_[b]) = w * jacobians_[b];
  return true;
}

CorrelatedRowsCost::CorrelatedRowsCost(const CorrelatedGroup* group, int member, int num_residuals)
    : group_(group), row_(group->Row(member)) {
  set_num_residuals(num_residuals);
  *mutable_parameter_block_sizes() = group->parameter_block_sizes();
}

}  // namespace beamcal
