beamcal_add_library(sim
  SOURCES scenario.cc synthetic.cc beam_model.cc locate.cc simulated_cell.cc
  DEPS beamcal::core)
