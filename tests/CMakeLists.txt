find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per tests/*_test.cc, linked against every library.
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
if(BEAMCAL_SANITIZE OR BEAMCAL_FUZZ)
  set(sanitized ON)
else()
  set(sanitized OFF)
endif()
foreach(source ${test_sources})
  get_filename_component(name ${source} NAME_WE)
  if(name MATCHES "_accuracy_test$" AND NOT BEAMCAL_BUILD_ACCURACY_TESTS)
    continue()
  endif()
  add_executable(${name} ${source})
  # The tests' own code runs little of the arithmetic (the libraries keep
  # -O3): -O1 compiles it 25-30% faster. Under the sanitizers (clang, ASan +
  # UBSan) -O0: a test's compile takes a half to a third of -O1's
  # (joint_estimator_test 20.3 -> 10.6 s, run_test 15.9 -> 5.4 s of CPU); in
  # all the test programs' sanitized build took 309 -> 210 s and their run
  # 253 -> 285-313 s (docs/BENCHMARKS.md, CI). IEEE arithmetic without contraction
  # (-std=c++17) gives the same numbers at every level.
  set(test_optimization $<IF:$<BOOL:${sanitized}>,-O0,-O1>)
  target_compile_options(${name} PRIVATE
    $<$<OR:$<CONFIG:Release>,$<CONFIG:RelWithDebInfo>>:${test_optimization}>)
  target_link_libraries(${name} PRIVATE beamcal_test_support GTest::gtest GTest::gtest_main
                        beamcal_warnings)
  # Test programs find the data and the beamcal program without environment,
  # so they also run outside ctest.
  target_compile_definitions(${name} PRIVATE
    BEAMCAL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    BEAMCAL_BIN_PATH="$<TARGET_FILE:beamcal>")
  add_dependencies(${name} beamcal)
  # *_accuracy_test.cc are the Monte Carlo gates: label "accuracy".
  if(name MATCHES "_accuracy_test$")
    # COST: the long gates start first, so that two jobs end together.
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                         PROPERTIES LABELS accuracy TIMEOUT 900 COST 100)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endforeach()

add_library(beamcal_test_support INTERFACE)
target_link_libraries(beamcal_test_support INTERFACE GTest::gmock)
foreach(lib core export residuals estimator locate sim motions driver bench)
  if(TARGET beamcal_${lib})
    target_link_libraries(beamcal_test_support INTERFACE beamcal::${lib})
  endif()
endforeach()
target_include_directories(beamcal_test_support INTERFACE ${PROJECT_SOURCE_DIR})

# The exported package: install into a fresh prefix and build a project that
# does find_package(beamcal) and links beamcal::estimator (label "install").
add_test(NAME InstallAndConsume
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                 -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                 -DWORK_DIR=${PROJECT_BINARY_DIR}/install_consumer
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer.cmake)
set_tests_properties(InstallAndConsume PROPERTIES LABELS install TIMEOUT 600)

# Fixed-beam sessions made by an implementation of the physics of its own
# (tests/external_fixed_beam.py, Python's standard library only), estimated
# by the program (label "accuracy": a Monte Carlo of 40 sessions).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME ExternalFixedBeamSessions
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/external_fixed_beam.py
                   --beamcal=$<TARGET_FILE:beamcal> --sessions=40 --seed=7
                   --keep=${PROJECT_BINARY_DIR}/external_fixed_beam)
  set_tests_properties(ExternalFixedBeamSessions PROPERTIES LABELS accuracy TIMEOUT 600 COST 1000)
  # beamcal run against a fixed-beam unit's driver written apart from it
  # (tests/external_fixed_beam_driver.py, the same physics): both plans,
  # noise-free exact and noisy within the reported sigmas.
  add_test(NAME ExternalFixedBeamDriver
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/external_fixed_beam_driver.py
                   --beamcal=$<TARGET_FILE:beamcal> --cells=3 --seed=21)
  set_tests_properties(ExternalFixedBeamDriver PROPERTIES TIMEOUT 600 COST 100)
  # Located-TCP sessions of a noisy robot made apart from beamcal
  # (tests/external_robot_noise.py, its own rotations and cells): robot
  # noise declared, left out (refused), estimated, and an exact robot.
  add_test(NAME ExternalRobotNoiseSessions
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/external_robot_noise.py
                   --beamcal=$<TARGET_FILE:beamcal> --sessions=40 --seed=17
                   --keep=${PROJECT_BINARY_DIR}/external_robot_noise)
  set_tests_properties(ExternalRobotNoiseSessions PROPERTIES LABELS accuracy TIMEOUT 600 COST 100)
endif()
