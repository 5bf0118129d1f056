// Algebraic initial estimate for any motion set with enough rotation.
#ifndef BEAMCAL_ESTIMATOR_LINEAR_INITIALIZER_H_
#define BEAMCAL_ESTIMATOR_LINEAR_INITIALIZER_H_

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "core/option_check.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"

namespace beamcal {

struct LinearInitializerOptions {
  // The located points are treated as coplanar (and the third column of R is
  // completed by a cross product) when the smallest singular value of their
  // centred spread is below this fraction of the largest; as collinear when
  // the middle one is; as one point when the largest is below this fraction
  // of the points' distance from the origin of {S} (1 mm at least).
  double coplanar_ratio = 1e-6;
  // Eigenvalues of the scaled normal matrix below this fraction of the
  // largest are a null space: the solution is then the minimum-norm one and
  // `determined` is false.
  double rank_tolerance = 1e-12;

  Status Check() const {
    return OptionCheck("LinearInitializerOptions")
        .Greater("coplanar_ratio", coplanar_ratio, 0.0)
        .Greater("rank_tolerance", rank_tolerance, 0.0);
  }
};

struct LinearEstimate {
  CalibrationParameters parameters;
  bool determined = true;  // False when the linear system had a null space.
};

// Solves R m_j + p - R_Fj t = p_Fj (FORMAT.md's model with m_j = tcp_S of
// observation j; reference tools' t on the right-hand side) for vec(R) as a
// free 3x3, p and every unknown t:
//
//   [m_j^T (x) I3, I3, -R_Fj] [vec R; p; t] = p_Fj,
//
// projects R onto SO(3) with the SVD (U diag(1, 1, det(U V^T)) V^T), then
// solves [I3, -R_Fj] [p; t] = p_Fj - R m_j again with R fixed. Needs >= 5
// located observations, rotations about two axes and non-coplanar points for
// the first step; points that span fewer directions are handled by solving
// for as many columns of R in the basis of their spread and completing the
// rest: two for a plane (one circle), one for a line, none for one point (a
// pivot: R is then the identity, and the second step is the least-squares
// pivot solve [R_Fj, -I3] [t; p] = -p_Fj for m_j = 0).
// `points[j]` is the located TCP of observation j (nullopt: not used).
StatusOr<LinearEstimate> LinearInitialize(const Session& session,
                                          const std::vector<std::optional<Eigen::Vector3d>>& points,
                                          const LinearInitializerOptions& options = {});

// The located TCPs of the session (tcp_S), nullopt where there is none.
std::vector<std::optional<Eigen::Vector3d>> LocatedPoints(const Session& session);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_LINEAR_INITIALIZER_H_
