// printf-style formatting of numbers and points for messages.
#ifndef BEAMCAL_CORE_TEXT_H_
#define BEAMCAL_CORE_TEXT_H_

#include <Eigen/Core>
#include <string>

namespace beamcal {

// `v` through one printf conversion (e.g. "%.3f", "%.3g").
std::string FormatNumber(const char* format, double v);
// "(x, y, z)", each with three decimals (mm in messages).
std::string FormatPoint(const Eigen::Vector3d& p);

}  // namespace beamcal

#endif  // BEAMCAL_CORE_TEXT_H_
