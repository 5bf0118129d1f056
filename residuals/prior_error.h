// Prior on the sensor height.
#ifndef BEAMCAL_RESIDUALS_PRIOR_ERROR_H_
#define BEAMCAL_RESIDUALS_PRIOR_ERROR_H_

#include "ceres/cost_function.h"

namespace beamcal {

// The common mounting plane gives the height of {S} in {B} (paper III-D,
// session prior sensor_height): r = (p_z - value) / sigma.
// Parameter: sensor position p = p_S^B.
class SensorHeightPriorError {
 public:
  SensorHeightPriorError(double value, double sigma) : value_(value), inverse_sigma_(1.0 / sigma) {}

  template <typename T>
  bool operator()(const T* const sensor_position, T* residual) const {
    residual[0] = (sensor_position[2] - T(value_)) * T(inverse_sigma_);
    return true;
  }

  static ceres::CostFunction* Create(double value, double sigma);

 private:
  const double value_;
  const double inverse_sigma_;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_PRIOR_ERROR_H_
