# The commit is read at every build, not only at configure time (version.cc
# changes only when it does).
set(version_source ${CMAKE_CURRENT_BINARY_DIR}/version.cc)
add_custom_target(beamcal_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${version_source}
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${version_source}
  VERBATIM)

add_executable(beamcal main.cc bench.cc check.cc check_simulation.cc command_line.cc
  demo.cc estimate.cc export.cc flags.cc format_util.cc history.cc output.cc provenance.cc run.cc
  sim_driver.cc simulate.cc simulate_fixed_beam.cc summary.cc validate.cc ${version_source})
add_dependencies(beamcal beamcal_version)
target_link_libraries(beamcal PRIVATE beamcal::core beamcal::export beamcal::estimator beamcal::locate
  beamcal::sim beamcal::motions beamcal::driver
  beamcal::bench gflags Threads::Threads nlohmann_json::nlohmann_json
  beamcal_warnings)
install(TARGETS beamcal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
