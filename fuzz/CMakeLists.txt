# libFuzzer targets (clang; configure with -DBEAMCAL_FUZZ=ON
# -DCMAKE_CXX_COMPILER=clang++, which also turns on ASan and UBSan).
foreach(name session_reader_fuzzer estimate_fuzzer)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE beamcal::core beamcal::estimator beamcal_warnings)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
