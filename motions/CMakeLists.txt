beamcal_add_library(motions
  SOURCES check_plan.cc fixed_beam_plan.cc fixed_beam_run.cc planning_model.cc plan_io.cc procedure.cc
  DEPS beamcal::core beamcal::estimator beamcal::locate beamcal::sim
  PRIVATE nlohmann_json::nlohmann_json)
