find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per tests/*_test.cc, linked against every library.
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(source ${test_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE beamcal_test_support GTest::gtest GTest::gtest_main
                        beamcal_warnings)
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    PROPERTIES ENVIRONMENT "BEAMCAL_BIN=$<TARGET_FILE:beamcal>;BEAMCAL_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}/data"
    DISCOVERY_TIMEOUT 60)
endforeach()

add_library(beamcal_test_support INTERFACE)
target_link_libraries(beamcal_test_support INTERFACE GTest::gmock)
foreach(lib core residuals estimator sim motions bench)
  if(TARGET beamcal_${lib})
    target_link_libraries(beamcal_test_support INTERFACE beamcal::${lib})
  endif()
endforeach()
target_include_directories(beamcal_test_support INTERFACE ${PROJECT_SOURCE_DIR})
