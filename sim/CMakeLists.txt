beamcal_add_library(sim
  SOURCES scenario.cc synthetic.cc beam_model.cc simulated_cell.cc fixed_beam_cell.cc
  DEPS beamcal::core)
