// Root and minimum bracketing on one parameter, for the simulator's exact
// beam geometry: where a convex distance function (distance minus radius)
// crosses zero.
#ifndef BEAMCAL_SIM_BRACKETING_H_
#define BEAMCAL_SIM_BRACKETING_H_

#include <algorithm>
#include <cmath>

namespace beamcal {

// Numerical boundaries stop at this relative width (mm, or radians), or
// where the distance is the radius to kDistanceTolerance (mm).
constexpr double kRootTolerance = 1e-13;
constexpr double kDistanceTolerance = 1e-14;
// The boundary between a blocked (f <= 0) and a clear (f > 0) parameter, by
// the Illinois variant of regula falsi: it keeps a bracket like bisection,
// but on the smooth distance function converges superlinearly (~10
// evaluations instead of ~50).
template <typename F>
double Boundary(const F& f, double blocked, double clear) {
  double f_blocked = f(blocked), f_clear = f(clear);
  int kept = 0;  // +1: the clear end was kept last time, -1: the blocked end.
  for (int i = 0; i < 200; ++i) {
    if (std::abs(clear - blocked) <= kRootTolerance * std::max(1.0, std::abs(blocked))) break;
    double x = blocked - f_blocked * (clear - blocked) / (f_clear - f_blocked);
    if (!(std::abs(x - blocked) < std::abs(clear - blocked) &&
          std::abs(x - clear) < std::abs(clear - blocked)))
      x = 0.5 * (blocked + clear);
    const double fx = f(x);
    if (std::abs(fx) <= kDistanceTolerance) return x;
    if (fx <= 0.0) {
      blocked = x;
      f_blocked = fx;
      if (kept == 1) f_clear *= 0.5;
      kept = 1;
    } else {
      clear = x;
      f_clear = fx;
      if (kept == -1) f_blocked *= 0.5;
      kept = -1;
    }
  }
  return 0.5 * (blocked + clear);
}

// Golden-section search for the minimiser of a convex f on [lo, hi].
template <typename F>
double Minimiser(const F& f, double lo, double hi) {
  constexpr double kInvPhi = 0.6180339887498949;
  double a = lo, b = hi;
  double c = b - kInvPhi * (b - a), d = a + kInvPhi * (b - a);
  double fc = f(c), fd = f(d);
  while (b - a > kRootTolerance * std::max(1.0, std::abs(a))) {
    if (fc <= fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - kInvPhi * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + kInvPhi * (b - a);
      fd = f(d);
    }
  }
  return 0.5 * (a + b);
}

// The interval [*a, *b] of [lo, hi] where the convex f is <= 0 (blocked):
// its minimiser by golden section, then the boundary on each side. False
// when f is > 0 everywhere (nothing blocked).
template <typename F>
bool ConvexBlockedInterval(const F& f, double lo, double hi, double* a, double* b) {
  const double s = Minimiser(f, lo, hi);
  if (f(s) > 0.0) return false;
  *a = f(lo) <= 0.0 ? lo : Boundary(f, s, lo);
  *b = f(hi) <= 0.0 ? hi : Boundary(f, s, hi);
  return true;
}

}  // namespace beamcal

#endif  // BEAMCAL_SIM_BRACKETING_H_
