# libFuzzer targets (clang; configure with -DBEAMCAL_FUZZ=ON
# -DCMAKE_CXX_COMPILER=clang++, which also turns on ASan and UBSan).
if(BEAMCAL_FUZZ)
  foreach(name session_reader_fuzzer estimate_fuzzer result_reader_fuzzer check_report_fuzzer
               driver_answers_fuzzer)
    add_executable(${name} ${name}.cc)
    target_link_libraries(${name} PRIVATE beamcal::core beamcal::estimator beamcal_warnings)
    target_compile_options(${name} PRIVATE ${beamcal_fuzz_coverage})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
  target_link_libraries(driver_answers_fuzzer PRIVATE beamcal::driver beamcal::sim)
endif()

# The seed corpus generator (scripts/make_fuzz_corpus.sh); built on request.
add_executable(make_fuzz_corpus EXCLUDE_FROM_ALL make_corpus.cc)
target_link_libraries(make_fuzz_corpus PRIVATE beamcal::bench beamcal::driver Threads::Threads
                      beamcal_warnings)
