beamcal_add_library(estimator
  SOURCES motion_analysis.cc
  DEPS beamcal::core Ceres::ceres)
