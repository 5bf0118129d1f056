// Finds the motions in a session from the flange poses alone (the `stage`
// labels are never used): pure translations, arcs (rotations about one axis
// at a fixed flange position) and the distinct rotation axes.
#ifndef BEAMCAL_ESTIMATOR_MOTION_ANALYSIS_H_
#define BEAMCAL_ESTIMATOR_MOTION_ANALYSIS_H_

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/session.h"

namespace beamcal {

struct MotionOptions {
  // Two flange orientations closer than this are the same orientation.
  double same_orientation_deg = 0.01;
  // Two flange positions closer than this are the same position.
  double same_position_mm = 0.01;
  // Two rotation axes closer than this (either sign) are the same axis.
  double same_axis_deg = 0.5;
  // An arc's axis within this of z_B is vertical.
  double vertical_deg = 0.5;

  bool Check() const;
};

// Two observations of one tool at one flange orientation.
struct Translation {
  int from = 0;
  int to = 0;
  Eigen::Vector3d flange_move_in_base = Eigen::Vector3d::Zero();  // p_F(to) - p_F(from).
  // tcp_S(to) - tcp_S(from), when both were located.
  std::optional<Eigen::Vector3d> tcp_move_in_sensor;
};

// Three or more observations of one tool at one flange position whose
// orientations differ by rotations about one axis.
struct Arc {
  std::vector<int> observations;  // In order of increasing angle.
  Eigen::Vector3d axis_in_base = Eigen::Vector3d::UnitZ();  // Unit.
  Eigen::Vector3d flange_position = Eigen::Vector3d::Zero();
  std::vector<double> angles_deg;  // About axis_in_base, relative to the first.
  double span_deg = 0.0;
  bool vertical = false;
};

struct ToolMotions {
  std::string tool;
  std::vector<int> observations;
  // Observations grouped by flange orientation, in order of first appearance.
  std::vector<std::vector<int>> orientation_groups;
  std::vector<Translation> translations;  // Consecutive pairs within a group.
  std::vector<Arc> arcs;
  // Distinct axes (in {B}, unit) of the rotations between orientation groups,
  // with the largest rotation angle seen about each.
  std::vector<Eigen::Vector3d> rotation_axes;
  std::vector<double> rotation_angles_deg;
};

struct MotionSummary {
  std::vector<ToolMotions> tools;  // In the session's tool order; tools without observations are left out.

  const ToolMotions* Find(const std::string& tool) const {
    for (const auto& t : tools)
      if (t.tool == tool) return &t;
    return nullptr;
  }
};

MotionSummary AnalyzeMotions(const Session& session, const MotionOptions& options = MotionOptions());

// Relative rotation R_b R_a^T as a unit axis (in {B}) and angle in degrees
// in [0, 180]; the axis is arbitrary when the angle is 0.
void RelativeRotation(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b,
                      Eigen::Vector3d* axis, double* angle_deg);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_MOTION_ANALYSIS_H_
