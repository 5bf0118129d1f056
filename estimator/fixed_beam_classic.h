// The classic method of fixed-beam units (FORMAT.md, "Fixed-beam sensors"),
// this device's closed form: the centre of entry and exit of each crossing,
// the tool axis from the crossings at several flange orientations, the beam
// lines and from them the sensor frame, the tool's length from the search
// along its axis. Method "classic"; the joint estimate's initializer for
// sessions of latched edges alone. docs/CLOSED_FORM.md derives it.
#ifndef BEAMCAL_ESTIMATOR_FIXED_BEAM_CLASSIC_H_
#define BEAMCAL_ESTIMATOR_FIXED_BEAM_CLASSIC_H_

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "core/option_check.h"
#include "core/session.h"
#include "core/status.h"

namespace beamcal {

struct FixedBeamClassicOptions {
  // Crossings whose flange orientations are within this angle share one
  // orientation (a plane of crossing centres per beam), deg. > 0.
  double orientation_group_deg = 0.5;
  // An entry and an exit pair into a crossing only when the flange turned
  // less than this between them (a straight pass), deg. > 0.
  double max_pass_turn_deg = 0.05;
  // The crossing centres of one orientation and beam must spread this much
  // (RMS, mm) in a second direction to give a plane. > 0.
  double min_centre_spread_mm = 0.5;
  // Normals (unit vectors) that must span a plane for a beam's direction or
  // a tool axis: their second singular value at least this (0.01 is about
  // 0.6 deg between two). > 0.
  double min_normal_spread = 0.01;
  // A tip edge's path runs within this angle of the tool axis, deg. (0, 90).
  double max_tip_path_angle_deg = 45.0;
  // Two crossings of one beam at one orientation on opposite paths are one
  // two-way crossing, their centres averaged, where the centres are within
  // two_way_across_mm across the path and two_way_along_mm along it (an
  // unknown latency puts them |v| tau either way: the mean cancels it, as
  // these units' two-way search does). >= 0.
  double two_way_across_mm = 0.5;
  double two_way_along_mm = 5.0;

  Status Check() const {
    return OptionCheck("FixedBeamClassicOptions")
        .Greater("orientation_group_deg", orientation_group_deg, 0.0)
        .Greater("max_pass_turn_deg", max_pass_turn_deg, 0.0)
        .Greater("min_centre_spread_mm", min_centre_spread_mm, 0.0)
        .Greater("min_normal_spread", min_normal_spread, 0.0)
        .AtLeast("two_way_across_mm", two_way_across_mm, 0.0)
        .AtLeast("two_way_along_mm", two_way_along_mm, 0.0)
        .Greater("max_tip_path_angle_deg", max_tip_path_angle_deg, 0.0)
        .Less("max_tip_path_angle_deg", max_tip_path_angle_deg, 90.0);
  }
};

// One crossing: beam `beam` blocked and cleared in one pass of tool `tool`;
// the flange's orientation and the centre of the latched entry and exit
// positions, where the tool's axis meets the beam's line.
struct BeamCrossing {
  int tool = 0;
  int beam = 0;
  Eigen::Matrix3d flange_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d path = Eigen::Vector3d::Zero();  // Unit flange velocity; 0 without one.
  double speed_mm_s = 0.0;                         // |flange velocity|; 0 without one.
};

// An edge not paired into a crossing (its pass starts or ends with the beam
// blocked): where the path runs along the tool axis, the ball at its tip
// touching the beam.
struct UnpairedEdge {
  int tool = 0;
  int beam = 0;
  Pose base_from_flange;
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // 0 when not given.
};

struct FixedBeamEdges {
  std::vector<BeamCrossing> crossings;
  std::vector<UnpairedEdge> unpaired;
};

// The crossings and unpaired edges of the latched edges of `session`, each
// position corrected by the session's known latency. Per observation and
// beam, the edges in the order of their positions along the path (the
// velocity's direction; file order without one); a blocked edge pairs with
// the next clear one of its beam.
FixedBeamEdges PairLatchedEdges(const Session& session, const FixedBeamClassicOptions& options);

// The latency the two-way crossings show beyond the session's known one, ms:
// a latched position is late by v tau along the path, so the centres of a
// crossing one way and back lie 2 |v| tau apart along it. The median over
// the two-way pairs with velocities (a pair spoilt by noise does not move
// it); none without such a pair. The joint estimate's start for the latency.
std::optional<double> TwoWayLatencyMs(
    const Session& session, const FixedBeamClassicOptions& options = FixedBeamClassicOptions());

// The classic estimate of sensor frame and tool offsets. Unobservable (exit
// 3) naming what is missing where the crossings cannot determine it.
StatusOr<CalibrationResult> EstimateFixedBeamClassic(
    const Session& session, const FixedBeamClassicOptions& options = FixedBeamClassicOptions());

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_FIXED_BEAM_CLASSIC_H_
