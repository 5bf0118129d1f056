// Finds the motions in a session from the flange poses alone (the `stage`
// labels are never used): pure translations, arcs (rotations about one axis
// at a fixed flange position), families of vertical arcs and the
// reorientations between them, and the distinct rotation axes.
#ifndef BEAMCAL_ESTIMATOR_MOTION_ANALYSIS_H_
#define BEAMCAL_ESTIMATOR_MOTION_ANALYSIS_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/session.h"
#include "core/status.h"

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

  Status Check() const;
};

// Two observations of one tool at one flange orientation.
struct Translation {
  int from = 0;
  int to = 0;
  // p_F(to) - p_F(from).
  Eigen::Vector3d flange_move_in_base = Eigen::Vector3d::Zero();
  // tcp_S(to) - tcp_S(from), when both were located.
  std::optional<Eigen::Vector3d> tcp_move_in_sensor;
};

// Three or more observations of one tool at one flange position whose
// orientations differ by rotations about one axis.
struct Arc {
  std::vector<int> observations;                            // In order of increasing angle.
  Eigen::Vector3d axis_in_base = Eigen::Vector3d::UnitZ();  // Unit.
  Eigen::Vector3d flange_position = Eigen::Vector3d::Zero();
  std::vector<double> angles_deg;  // About axis_in_base, relative to the first.
  double span_deg = 0.0;
  bool vertical = false;
  // Vertical arcs only: z_B seen from the flange, R_F^T e_z, the same for
  // every member (a rotation about z_B leaves it unchanged). Vertical arcs
  // with the same vertical_in_flange form one family (index in order of first
  // appearance); -1 for arcs that are not vertical.
  Eigen::Vector3d vertical_in_flange = Eigen::Vector3d::UnitZ();
  int family = -1;
};

// The flange reorientation between two consecutive families of vertical arcs
// (the paper's iteration, III-C: the tool is turned to hang vertical). The
// tilt is what makes the tool's z and the sensor height separable (III-D).
struct Reorientation {
  // Indices into ToolMotions::arcs: the first arc of the earlier family and
  // the first arc of the next one.
  int from_arc = 0;
  int to_arc = 0;
  // R_F(to) R_F(from)^T between the two arcs' first observations (session
  // order), as a unit axis in {B} and an angle.
  Eigen::Vector3d axis_in_base = Eigen::Vector3d::UnitX();
  double angle_deg = 0.0;
  // Angle between the two families' vertical_in_flange, in [0, 180].
  double tilt_deg = 0.0;
};

struct ToolMotions {
  std::string tool;
  std::vector<int> observations;
  // Observations grouped by flange orientation, in order of first appearance.
  std::vector<std::vector<int>> orientation_groups;
  std::vector<Translation> translations;  // Consecutive pairs within a group.
  std::vector<Arc> arcs;                  // In order of their first observation.
  int families = 0;                       // Families of vertical arcs.
  // One per consecutive pair of families.
  std::vector<Reorientation> reorientations;
  // Distinct axes (in {B}, unit) of the rotations between orientation groups,
  // with the largest rotation angle seen about each.
  std::vector<Eigen::Vector3d> rotation_axes;
  std::vector<double> rotation_angles_deg;
};

struct MotionSummary {
  // In the session's tool order; tools without observations are left out.
  std::vector<ToolMotions> tools;

  const ToolMotions* Find(const std::string& tool) const {
    for (const auto& t : tools)
      if (t.tool == tool) return &t;
    return nullptr;
  }
};

MotionSummary AnalyzeMotions(const Session& session,
                             const MotionOptions& options = MotionOptions());

// AnalyzeMotions in two steps, for a caller that may stop after the first
// (the closed form, whose rotation stage needs only the translations: on a
// session of general motions the rest is most of the analysis' cost).
// First: each tool's observations, orientation groups and translations.
MotionSummary AnalyzeTranslations(const Session& session, const MotionOptions& options);
// Then: the arcs, families and rotation axes of each tool of `summary`.
void AnalyzeRotations(const Session& session, const MotionOptions& options, MotionSummary* summary);

// Relative rotation R_b R_a^T as a unit axis (in {B}) and angle in degrees
// in [0, 180]; the axis is arbitrary when the angle is 0.
void RelativeRotation(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b,
                      Eigen::Vector3d* axis, double* angle_deg);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_MOTION_ANALYSIS_H_
