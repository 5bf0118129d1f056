#include "estimator/tool_check_state.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace beamcal {
namespace {

int LabelIndex(const CalibrationResult& c, const std::string& label) {
  for (size_t i = 0; i < c.covariance_labels.size(); ++i)
    if (c.covariance_labels[i] == label) return static_cast<int>(i);
  return -1;
}

}  // namespace

StatusOr<StoredState> ReadStoredState(const CalibrationResult& c) {
  StoredState s;
  s.rotation = c.base_from_sensor.rotation.normalized();
  auto add = [&](const std::string& label, double value) -> Status {
    const int i = LabelIndex(c, label);
    if (i < 0) return Status::InvalidInput("covariance.order: no \"" + label + "\"");
    if (!c.determined[i])
      return Status::Unobservable("the calibration does not determine " + label +
                                  " (its covariance is null): a check cannot compare against it; "
                                  "recalibrate with motions that determine it");
    s.labels.push_back(label);
    s.stored_index.push_back(i);
    s.x0.conservativeResize(s.x0.size() + 1);
    s.x0(s.x0.size() - 1) = value;
    return Status::Ok();
  };
  const char* axes = "xyz";
  Status st;
  for (int k = 0; k < 3 && st.ok(); ++k) st = add(std::string("rot_") + axes[k], 0.0);
  for (int k = 0; k < 3 && st.ok(); ++k)
    st = add(std::string("p_") + axes[k], c.base_from_sensor.translation(k));
  for (const ToolResult& tool : c.tools) {
    if (tool.reference || !st.ok()) continue;
    // A tool the calibration leaves undetermined is left out of the prior
    // (marginalized); checking it is refused in ReadCheckInput.
    bool determined = true;
    for (int k = 0; k < 3; ++k) {
      const int i = LabelIndex(c, tool.name + "." + axes[k]);
      determined = determined && i >= 0 && c.determined[i];
    }
    if (!determined) {
      s.undetermined_tools.push_back(tool.name);
      continue;
    }
    s.tool_index.push_back({tool.name, static_cast<int>(s.x0.size())});
    for (int k = 0; k < 3 && st.ok(); ++k) st = add(tool.name + "." + axes[k], tool.offset(k));
  }
  if (!st.ok()) return st;
  s.num_free = static_cast<int>(s.x0.size());
  for (const ToolResult& tool : c.tools) {
    if (!tool.reference) continue;
    s.tool_index.push_back({tool.name, static_cast<int>(s.x0.size())});
    s.x0.conservativeResize(s.x0.size() + 3);
    s.x0.tail<3>() = tool.offset;
    for (int k = 0; k < 3; ++k) {
      s.labels.push_back(tool.name + "." + axes[k]);
      s.stored_index.push_back(-1);
    }
  }
  Eigen::MatrixXd& covariance = s.covariance;
  covariance.resize(s.num_free, s.num_free);
  for (int i = 0; i < s.num_free; ++i)
    for (int j = 0; j < s.num_free; ++j)
      covariance(i, j) = c.covariance(s.stored_index[i], s.stored_index[j]);
  if (!covariance.allFinite()) return Status::InvalidInput("covariance.matrix: a non-finite entry");
  // S = Lambda^-1/2 V^T from the eigen-decomposition (the covariance may be
  // badly scaled: mm^2 beside rad^2, so no plain Cholesky of its inverse).
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(0.5 * (covariance + covariance.transpose()));
  const Eigen::VectorXd& lambda = eigen.eigenvalues();
  if (!(lambda.minCoeff() > 1e-15 * std::max(1e-300, lambda.maxCoeff())))
    return Status::InvalidInput(
        "covariance.matrix: not positive definite over the sensor pose and the tool offsets "
        "(smallest eigenvalue " +
        std::to_string(lambda.minCoeff()) + ")");
  s.sqrt_information =
      lambda.cwiseInverse().cwiseSqrt().asDiagonal() * eigen.eigenvectors().transpose();
  return s;
}

}  // namespace beamcal
