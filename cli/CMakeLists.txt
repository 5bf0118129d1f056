add_executable(beamcal main.cc command_line.cc flags.cc format_util.cc validate.cc)
target_link_libraries(beamcal PRIVATE beamcal::core beamcal::estimator gflags beamcal_warnings)
install(TARGETS beamcal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
