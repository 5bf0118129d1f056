#include "core/text.h"

#include <cstdio>

namespace beamcal {

std::string FormatNumber(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

std::string FormatPoint(const Eigen::Vector3d& p) {
  return "(" + FormatNumber("%.3f", p.x()) + ", " + FormatNumber("%.3f", p.y()) + ", " +
         FormatNumber("%.3f", p.z()) + ")";
}

}  // namespace beamcal
