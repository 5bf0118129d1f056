beamcal_add_library(residuals
  SOURCES residuals.cc correlated_rows_cost.cc edge_group_cost.cc robot_shift.cc
  DEPS beamcal::core Ceres::ceres)
