#include "cli/format_util.h"

#include <cmath>
#include <cstdio>

namespace beamcal::cli {

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

std::string Vec3(const Eigen::Vector3d& v, int digits) {
  return "(" + Fixed(v.x(), digits) + ", " + Fixed(v.y(), digits) + ", " + Fixed(v.z(), digits) + ")";
}

}  // namespace beamcal::cli
