beamcal_add_library(motions
  SOURCES planning_model.cc procedure.cc
  DEPS beamcal::core beamcal::estimator)
