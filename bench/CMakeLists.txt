# The Monte Carlo benchmark library (beamcal bench).
beamcal_add_library(bench
  SOURCES arc_sweep.cc fixed_beam_trial.cc monte_carlo.cc paper_sequence.cc report.cc simulation.cc
  DEPS beamcal::core beamcal::estimator beamcal::sim beamcal::motions)

# Micro-benchmarks: one Google Benchmark program built from bench/micro/*_benchmark.cc.
if(BEAMCAL_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB micro_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/micro/*_benchmark.cc)
  if(micro_sources)
    add_executable(beamcal_micro_benchmarks ${micro_sources})
    target_link_libraries(beamcal_micro_benchmarks PRIVATE benchmark::benchmark
                          benchmark::benchmark_main beamcal_warnings)
    foreach(lib core residuals estimator locate sim motions driver bench)
      if(TARGET beamcal_${lib})
        target_link_libraries(beamcal_micro_benchmarks PRIVATE beamcal::${lib})
      endif()
    endforeach()
  endif()
endif()

# The estimates of fixed simulated sessions at full precision, to compare two builds
# (scripts/compare_estimates.py): issue 16's results-unchanged check.
if(BEAMCAL_BUILD_BENCHMARKS)
  add_executable(beamcal_estimate_dump compare/estimate_dump.cc)
  target_link_libraries(beamcal_estimate_dump PRIVATE beamcal::bench beamcal::estimator
                        beamcal::sim beamcal_warnings)
  # The sessions the adaptive procedure makes of fixed seeds, hashed bit for bit: that a
  # change of the planner or the simulator leaves them exactly as they were.
  add_executable(beamcal_session_dump compare/session_dump.cc)
  target_link_libraries(beamcal_session_dump PRIVATE beamcal::bench beamcal::sim beamcal_warnings)
endif()
