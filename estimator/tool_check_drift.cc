#include "estimator/tool_check_drift.h"

#include <cmath>

#include "estimator/chi_square.h"

namespace beamcal {

StatusOr<DriftTest> TestDrift(const std::vector<DriftPoint>& points,
                              const Eigen::Vector3d& reference, double tolerance_mm, double alpha) {
  if (points.size() < 3) return Status::InvalidInput("a drift needs 3 or more checks");
  for (const DriftPoint& p : points)
    if (!((p.sigma.array() > 0.0).all()) || !p.offset.allFinite() || !std::isfinite(p.time_days))
      return Status::InvalidInput("a check without a finite offset and a positive sigma");
  DriftTest d;
  Eigen::Vector3d at_last;
  const double last = points.back().time_days;
  for (int k = 0; k < 3; ++k) {
    // Weighted least squares y = a + b t, w = 1 / sigma^2:
    //   b = sum w (t - tm)(y - ym) / sum w (t - tm)^2,  var b = 1 / sum w (t - tm)^2.
    double sw = 0.0, st = 0.0, sy = 0.0;
    for (const DriftPoint& p : points) {
      const double w = 1.0 / (p.sigma(k) * p.sigma(k));
      sw += w;
      st += w * p.time_days;
      sy += w * p.offset(k);
    }
    const double tm = st / sw, ym = sy / sw;
    double stt = 0.0, sty = 0.0;
    for (const DriftPoint& p : points) {
      const double w = 1.0 / (p.sigma(k) * p.sigma(k));
      stt += w * (p.time_days - tm) * (p.time_days - tm);
      sty += w * (p.time_days - tm) * (p.offset(k) - ym);
    }
    if (!(stt > 0.0)) return Status::InvalidInput("a drift needs checks at two or more times");
    d.slope_mm_per_day(k) = sty / stt;
    d.slope_sigma(k) = std::sqrt(1.0 / stt);
    d.chi2 += d.slope_mm_per_day(k) * d.slope_mm_per_day(k) * stt;
    at_last(k) = ym + d.slope_mm_per_day(k) * (last - tm);
  }
  // Sigmas near 0 against offsets far apart overflow the weights.
  if (!std::isfinite(d.chi2))
    return Status::InvalidInput(
        "the checks' sigmas are too small for their offsets to fit a drift");
  d.p_value = ChiSquareSurvival(d.chi2, 3);
  d.drifting = d.p_value < alpha;
  // |c + b s| = tol for the smallest s >= 0, c the fitted offset now.
  const Eigen::Vector3d c = at_last - reference, b = d.slope_mm_per_day;
  const double bb = b.squaredNorm();
  if (c.norm() >= tolerance_mm) {
    d.days_to_tolerance = 0.0;
  } else if (bb > 0.0) {
    const double cb = c.dot(b);
    d.days_to_tolerance =
        (-cb + std::sqrt(cb * cb - bb * (c.squaredNorm() - tolerance_mm * tolerance_mm))) / bb;
  }
  return d;
}

}  // namespace beamcal
