#include "sim/beam_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "glog/logging.h"
#include "sim/bracketing.h"

namespace beamcal {
namespace {

// The capsule distance at an end of the ball's interval may undercut the
// ball's by this much before the shank counts as reaching there, mm. It
// bounds the error of an accepted closed-form edge.
constexpr double kShankSlack = 1e-9;
// Steps of the search for an unblocked direction, radians: coarse first, and
// fine only when every coarse direction is blocked.
constexpr double kCoarseDirectionStep = 5.0 * kPi / 180.0;
constexpr double kFineDirectionStep = 0.5 * kPi / 180.0;

double PointToSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                      const Eigen::Vector3d& b) {
  const Eigen::Vector3d d = b - a;
  const double dd = d.squaredNorm();
  const double t = dd > 0.0 ? std::clamp((p - a).dot(d) / dd, 0.0, 1.0) : 0.0;
  return (p - a - t * d).norm();
}

// Along a translation the beam line moves parallel to itself, and the
// distance from a translating line to a convex set is convex in the
// translation: the blocked set is one interval (sim/bracketing.h).
template <typename F>
void NumericLinear(const F& f, double lo, double hi, std::vector<Interval>* out) {
  Interval blocked;
  if (ConvexBlockedInterval(f, lo, hi, &blocked.lo, &blocked.hi)) out->push_back(blocked);
}

// Directions (absolute, in {S}, radians) of the lines through R's origin that
// meet the capsule's cross-section K: one interval mod pi, as K is convex and
// does not hold the origin (checked by the caller). `seed` is a blocked
// direction.
template <typename G>
bool NumericDirections(const G& g, double seed, double* first, double* last) {
  for (const double step : {kCoarseDirectionStep, kFineDirectionStep}) {
    for (int j = 1; j * step < kPi; ++j) {
      const double clear = seed + j * step;
      if (g(clear) > 0.0) {
        *last = Boundary(g, seed, clear);
        *first = Boundary(g, seed, clear - kPi);  // The same line as `clear`.
        return true;
      }
    }
  }
  return false;  // No unblocked direction at the fine step.
}

// Emits the theta intervals in which a beam at beam_deg points into the
// direction interval [first, last] (absolute degrees, mod 180).
void EmitAngular(double first_deg, double last_deg, double beam_deg, double lo, double hi,
                 std::vector<Interval>* out) {
  const double a = first_deg - beam_deg, b = last_deg - beam_deg;
  for (double m = std::ceil((lo - b) / 180.0); a + 180.0 * m <= hi; m += 1.0)
    out->push_back({std::max(lo, a + 180.0 * m), std::min(hi, b + 180.0 * m)});
}

void AngularIntervals(const Capsule& capsule, double beam_deg, const SensorAxes& q, double lo,
                      double hi, std::vector<Interval>* out) {
  const double rho = capsule.radius;
  const Eigen::Vector3d origin = q.Position();
  auto g = [&](double direction) {
    const BeamLine line{origin, Eigen::Vector3d(std::cos(direction), std::sin(direction), 0.0)};
    return BeamDistance(capsule, line) - rho;
  };
  const double dz = capsule.tcp.z() - q.z;
  const Eigen::Vector2d v = (capsule.tcp - origin).head<2>();
  double seed;
  if (dz * dz <= rho * rho) {
    // The ball's cross-section is a disk of radius rc at distance d from the
    // origin in direction psi; the line at direction phi is at distance
    // d |sin(phi - psi)| from its centre, so it is blocked for
    // |phi - psi| <= asin(rc / d) (mod pi), and always when d <= rc.
    const double rc = std::sqrt(rho * rho - dz * dz);
    const double d = v.norm();
    if (d <= rc) {
      out->push_back({lo, hi});
      return;
    }
    const double beta = std::asin(rc / d), psi = std::atan2(v.y(), v.x());
    if (g(psi - beta) >= -kShankSlack && g(psi + beta) >= -kShankSlack) {
      EmitAngular((psi - beta) * kRadToDeg, (psi + beta) * kRadToDeg, beam_deg, lo, hi, out);
      return;
    }
    seed = psi;
  } else {
    // No ball here; the shank may still cut the plane. The axis point nearest
    // the plane: if it is within rho of it, its projection lies in K.
    const double span = capsule.top.z() - capsule.tcp.z();
    const double t = span != 0.0 ? std::clamp((q.z - capsule.tcp.z()) / span, 0.0, 1.0) : 0.0;
    const Eigen::Vector3d p = capsule.tcp + t * (capsule.top - capsule.tcp);
    if (std::abs(p.z() - q.z) > rho) return;
    const Eigen::Vector2d w = (p - origin).head<2>();
    seed = std::atan2(w.y(), w.x());
  }
  double first, last;
  if (PointToSegment(origin, capsule.tcp, capsule.top) <= rho ||
      !NumericDirections(g, seed, &first, &last)) {
    out->push_back({lo, hi});
    return;
  }
  EmitAngular(first * kRadToDeg, last * kRadToDeg, beam_deg, lo, hi, out);
}

void LinearIntervals(const Capsule& capsule, double beam_deg, const SensorAxes& q, ScanAxis axis,
                     double lo, double hi, std::vector<Interval>* out) {
  const double rho = capsule.radius;
  const double inf = std::numeric_limits<double>::infinity();
  auto f = [&](double s) {
    return BeamDistance(capsule, BeamLineAt(beam_deg, WithAxis(q, axis, s))) - rho;
  };
  const BeamLine line0 = BeamLineAt(beam_deg, WithAxis(q, axis, 0.0));
  const Eigen::Vector2d n(-line0.direction.y(),
                          line0.direction.x());  // In-plane beam normal.
  const Eigen::Vector3d to_tcp = capsule.tcp - line0.point;
  // The ball's interval. A z scan keeps the in-plane distance a of the TCP
  // from the line: blocked for |z - tcp_z| <= sqrt(rho^2 - a^2). An x or y
  // scan at height z cuts the ball in a disk of radius rc; the signed
  // in-plane distance G - s (n . axis) must be within +-rc.
  double ball_lo = inf, ball_hi = -inf;
  if (axis == ScanAxis::kZ) {
    const double a = n.dot(to_tcp.head<2>());
    if (a * a <= rho * rho) {
      const double w = std::sqrt(rho * rho - a * a);
      ball_lo = capsule.tcp.z() - w;
      ball_hi = capsule.tcp.z() + w;
    }
  } else {
    const double dz = to_tcp.z();
    if (dz * dz <= rho * rho) {
      const double rc = std::sqrt(rho * rho - dz * dz);
      const double g = n.dot(to_tcp.head<2>());
      const double na = axis == ScanAxis::kX ? n.x() : n.y();
      if (std::abs(na) < 1e-12) {
        if (std::abs(g) <= rc) {
          ball_lo = -inf;
          ball_hi = inf;
        }
      } else {
        ball_lo = std::min((g - rc) / na, (g + rc) / na);
        ball_hi = std::max((g - rc) / na, (g + rc) / na);
      }
    }
  }
  const double clip_lo = std::max(lo, ball_lo), clip_hi = std::min(hi, ball_hi);
  if (clip_lo <= clip_hi) {
    // The capsule's interval holds the ball's; they are equal where the
    // capsule distance at each end inside the scan is still the ball's.
    if ((ball_lo <= lo || f(ball_lo) >= -kShankSlack) &&
        (ball_hi >= hi || f(ball_hi) >= -kShankSlack)) {
      out->push_back({clip_lo, clip_hi});
      return;
    }
  } else {
    // No ball in the scan: only the shank could block, within its z extent.
    const double z_min = std::min(capsule.tcp.z(), capsule.top.z()) - rho;
    const double z_max = std::max(capsule.tcp.z(), capsule.top.z()) + rho;
    const double scan_lo = axis == ScanAxis::kZ ? lo : q.z;
    const double scan_hi = axis == ScanAxis::kZ ? hi : q.z;
    if (scan_hi < z_min || scan_lo > z_max) return;
  }
  NumericLinear(f, lo, hi, out);
}

}  // namespace

LineSegmentApproach LineToSegment(const Eigen::Vector3d& point,
                                  const Eigen::Vector3d& unit_direction, const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b) {
  // Closest points of p + l u and a + t (b - a): minimising over l first
  // leaves the components normal to u, |r_n + t d_n|^2, minimised over
  // t in [0, 1].
  const Eigen::Vector3d d = b - a, r = a - point;
  const Eigen::Vector3d r_n = r - unit_direction.dot(r) * unit_direction;
  const Eigen::Vector3d d_n = d - unit_direction.dot(d) * unit_direction;
  const double dd = d_n.squaredNorm();
  const double t = dd > 0.0 ? std::clamp(-r_n.dot(d_n) / dd, 0.0, 1.0) : 0.0;
  return {(r_n + t * d_n).norm(), t};
}

BeamLine BeamLineAt(double beam_deg, const SensorAxes& q) {
  const double direction = (beam_deg + q.theta_deg) * kDegToRad;
  return {q.Position(), Eigen::Vector3d(std::cos(direction), std::sin(direction), 0.0)};
}

double BeamDistance(const Capsule& capsule, const BeamLine& line) {
  return LineToSegment(line.point, line.direction, capsule.tcp, capsule.top).distance;
}

void AppendBlockedIntervals(const Capsule& capsule, double beam_deg, const SensorAxes& q,
                            ScanAxis axis, double lo, double hi, std::vector<Interval>* out) {
  // SimulatedCell::Scan refuses a scan without an axis or outside the travel
  // (NaN included) and orders lo, hi before it calls this.
  CHECK(axis != ScanAxis::kUnknown);
  CHECK_LE(lo, hi);
  if (axis == ScanAxis::kTheta) {
    AngularIntervals(capsule, beam_deg, q, lo, hi, out);
  } else {
    LinearIntervals(capsule, beam_deg, q, axis, lo, hi, out);
  }
}

}  // namespace beamcal
