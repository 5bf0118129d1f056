beamcal_add_library(sim
  SOURCES scenario.cc
  DEPS beamcal::core)
