// `beamcal check`: a short session of the mounted tool(s) against a stored
// calibration (FORMAT.md, "Checking a tool"; the statistics in docs/CHECK.md).
//
// The stored calibration's state (sensor rotation and position, every tool
// offset) enters as a Gaussian prior with the stored covariance (a full
// square-root-information prior); a tool shift d per checked tool (in {F})
// and, where the check's flange orientations tell them apart, a sensor shift
// (in {B}) are free. Each shift is tested by the chi-square of its estimate
// against its marginal covariance, with dof its determined rank.
#ifndef BEAMCAL_ESTIMATOR_TOOL_CHECK_H_
#define BEAMCAL_ESTIMATOR_TOOL_CHECK_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "ceres/ceres.h"
#include "core/session.h"
#include "core/status.h"

namespace beamcal {

struct ToolCheckOptions {
  // A tool whose shift norm exceeds this is out of tolerance, mm.
  double tolerance_mm = 0.2;
  // Significance level of each shift's test.
  double alpha = 0.01;
  // A direction of the sensor shift counts as told apart from the tool shift
  // when its singular value, in the scaled geometry (mm, and radians times
  // the sensor's radius), exceeds this fraction of the tool shift's largest.
  // Judged at the stored calibration from the poses (no noise enters), so it
  // is the same for any sigma.
  double rank_tolerance = 1e-3;
  ceres::Solver::Options solver;
  // Names of the two inputs in error messages (their file names).
  std::string calibration_name = "calibration";
  std::string session_name = "check session";

  ToolCheckOptions();
  // InvalidInput naming the first field out of its bounds.
  Status Check() const;
};

struct ToolShiftResult {
  std::string name;
  Eigen::Vector3d offset_before = Eigen::Vector3d::Zero();  // Stored, in {F}.
  Eigen::Vector3d offset_now = Eigen::Vector3d::Zero();     // offset_before + shift.
  Eigen::Vector3d shift_mm = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // Of shift_mm, mm^2.
  double chi2 = 0.0;
  int dof = 3;
  double p_value = 1.0;
  std::string verdict;  // "unchanged", "changed", "out-of-tolerance".

  Eigen::Vector3d ShiftSigma() const { return covariance.diagonal().cwiseSqrt(); }
};

struct SensorShiftResult {
  bool tested = false;  // False: one flange orientation ("not-tested").
  // The sensor shift where determined (null components are not): position in
  // {B} (mm) and rotation (deg, a rotation vector in {B}); nullopt where the
  // check determines no direction of it.
  std::optional<Eigen::Vector3d> shift_p_mm;
  std::optional<Eigen::Vector3d> shift_rot_deg;
  double chi2 = 0.0;
  int dof = 0;
  double p_value = 1.0;
  std::string verdict;  // "unchanged", "moved", "not-tested".
};

struct ToolCheckReport {
  std::vector<ToolShiftResult> tools;  // In the check session's tool order.
  SensorShiftResult sensor;
  double tolerance_mm = 0.0;
  double alpha = 0.0;
  std::string verdict;  // "ok", "out-of-tolerance", "sensor-moved".
  std::string advice;
  std::vector<std::string> warnings;
  double sigma_tcp_mm = 0.0;  // Noise of a located coordinate as used (largest axis).
  // The calibration with the new tool offsets (the sensor as stored unless
  // it moved) and the covariance of the state now: what --update writes.
  CalibrationResult updated;
};

// Fails with InvalidInput for options that fail their Check(), a check
// session whose tools are not in the calibration or whose observations have
// no located TCP, and with Unobservable when the calibration does not
// determine the sensor or a checked tool (its covariance entries are null).
StatusOr<ToolCheckReport> CheckTools(const CalibrationResult& calibration, const Session& check,
                                     const ToolCheckOptions& options = ToolCheckOptions());

// What a check of these flange poses would find, predicted at the stored
// calibration (the plan's question): the covariance of each tool's shift
// and whether the sensor shift can be told apart.
struct ToolCheckPrediction {
  std::vector<std::string> tools;
  std::vector<Eigen::Matrix3d> shift_covariance;  // Per tool, mm^2.
  int sensor_rank = 0;                            // Determined sensor-shift directions.
  bool sensor_tested = false;

  // The power of the tool's test at level alpha against a shift of `size`
  // mm in its worst direction (the largest eigenvalue of the covariance), and
  // against the shift `shift` itself.
  double WorstCasePower(int tool, double size_mm, double alpha) const;
  double Power(int tool, const Eigen::Vector3d& shift_mm, double alpha) const;
};

// The observations need flange poses and tools only (their tcp_S, if any, is
// ignored; the prediction uses the calibration's). sigma_tcp: per axis of {S}.
// Fails as CheckTools does.
StatusOr<ToolCheckPrediction> PredictToolCheck(
    const CalibrationResult& calibration, const Session& check, const Eigen::Vector3d& sigma_tcp,
    const ToolCheckOptions& options = ToolCheckOptions());

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_TOOL_CHECK_H_
