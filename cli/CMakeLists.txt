add_executable(beamcal main.cc command_line.cc estimate.cc flags.cc format_util.cc summary.cc
  validate.cc)
target_link_libraries(beamcal PRIVATE beamcal::core beamcal::estimator gflags Threads::Threads
  beamcal_warnings)
install(TARGETS beamcal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
