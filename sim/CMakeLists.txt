beamcal_add_library(sim
  SOURCES scenario.cc beam_model.cc
  DEPS beamcal::core)
