beamcal_add_library(residuals
  SOURCES residuals.cc
  DEPS beamcal::core Ceres::ceres)
