// Which beams a ball-nosed tool blocks: the exact geometry of the simulator.
//
// The tool is a capsule: every point within `radius` of the segment from the
// TCP to the flange origin (the ball on the TCP and a shank of the same
// radius). Beam k is the line through R's origin along beams_deg[k] in R's
// xy-plane. It is blocked iff the distance between its centre line and the
// segment is <= radius, where radius already holds half the beam width.
#ifndef BEAMCAL_SIM_BEAM_MODEL_H_
#define BEAMCAL_SIM_BEAM_MODEL_H_

#include <Eigen/Core>
#include <vector>

#include "core/axes.h"
#include "core/geometry.h"
#include "core/session.h"

namespace beamcal {

struct Capsule {
  Eigen::Vector3d tcp = Eigen::Vector3d::Zero();  // Ball centre, in {S}.
  Eigen::Vector3d top = Eigen::Vector3d::Zero();  // Other end of the axis (flange origin), {S}.
  double radius = 0.0;                            // Tool radius + beam_width / 2, mm.
};

// Closest approach of an infinite line to a segment [a, b].
struct LineSegmentApproach {
  double distance = 0.0;
  double t = 0.0;  // Segment parameter of the closest point: 0 at a, 1 at b.
};
LineSegmentApproach LineToSegment(const Eigen::Vector3d& point,
                                  const Eigen::Vector3d& unit_direction, const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b);

// Centre line of the beam at `beam_deg` in {R} when the sensor is at axes q,
// in {S}.
BeamLine BeamLineAt(double beam_deg, const SensorAxes& q);

// Distance from the beam's centre line to the capsule's axis segment.
double BeamDistance(const Capsule& capsule, const BeamLine& line);
inline bool Blocks(const Capsule& capsule, const BeamLine& line) {
  return BeamDistance(capsule, line) <= capsule.radius;
}

struct Interval {
  double lo = 0.0;
  double hi = 0.0;
};

// Appends, in increasing order and clipped to [lo, hi], the values of `axis`
// (mm, or degrees for theta) at which the beam at `beam_deg` is blocked while
// the sensor sits at q with that one axis changed. The capsule is convex, so a
// linear axis gives at most one interval and theta at most one per half turn.
// The ball's interval is computed in closed form and kept when the capsule
// distance at its ends is the ball's (the shank is not nearer there);
// otherwise the capsule distance is solved numerically (to ~1e-12).
void AppendBlockedIntervals(const Capsule& capsule, double beam_deg, const SensorAxes& q,
                            ScanAxis axis, double lo, double hi, std::vector<Interval>* out);

}  // namespace beamcal

#endif  // BEAMCAL_SIM_BEAM_MODEL_H_
