// The stored calibration as a tool check's prior (estimator/tool_check.cc;
// docs/CHECK.md, "The model"). Internal to the check.
#ifndef BEAMCAL_ESTIMATOR_TOOL_CHECK_STATE_H_
#define BEAMCAL_ESTIMATOR_TOOL_CHECK_STATE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <utility>
#include <vector>

#include "core/session.h"
#include "core/status.h"

namespace beamcal {

// The calibration's state as one parameter vector x in the result's
// covariance order, restricted to its determined entries, with rotation,
// position and tool offsets located; reference tools are constant entries
// appended at the end.
struct StoredState {
  Eigen::Quaterniond rotation;       // R0 (x holds the tangent, 0 at the stored value).
  Eigen::VectorXd x0;                // Stored values.
  std::vector<int> stored_index;     // Row of each x entry in the stored covariance (-1: constant).
  std::vector<std::string> labels;   // Of each x entry.
  int num_free = 0;                  // x[0, num_free) have the prior; the rest are constant.
  Eigen::MatrixXd covariance;        // num_free x num_free, stored.
  Eigen::MatrixXd sqrt_information;  // S^T S = covariance^-1.
  std::vector<std::pair<std::string, int>> tool_index;  // Tool name -> start of its offset in x.
  std::vector<std::string> undetermined_tools;          // Left out: null covariance.

  int ToolIndex(const std::string& name) const {
    for (const auto& [n, i] : tool_index)
      if (n == name) return i;
    return -1;
  }
};

// Fails with InvalidInput for a covariance without a needed label, with a
// non-finite entry or not positive definite, and with Unobservable where the
// calibration does not determine the sensor.
StatusOr<StoredState> ReadStoredState(const CalibrationResult& c);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_TOOL_CHECK_STATE_H_
