cmake_minimum_required(VERSION 3.16)
project(beamcal VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BEAMCAL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(BEAMCAL_BUILD_ACCURACY_TESTS "Build the Monte Carlo gates (tests/*_accuracy_test.cc)" ON)
option(BEAMCAL_BUILD_BENCHMARKS "Build the Google Benchmark micro-benchmarks" ON)
option(BEAMCAL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BEAMCAL_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(glog REQUIRED)
find_package(gflags REQUIRED)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(Threads REQUIRED)

# Warnings apply to our own targets only, through this interface library.
add_library(beamcal_warnings INTERFACE)
target_compile_options(beamcal_warnings INTERFACE -Wall -Wextra)

if(BEAMCAL_SANITIZE OR BEAMCAL_FUZZ)
  set(sanitize_flags -fsanitize=address,undefined -fno-omit-frame-pointer
                     -fno-sanitize-recover=undefined)
  if(BEAMCAL_FUZZ)
    # The sanitizers' and libFuzzer's reports need files and lines only: line
    # tables instead of RelWithDebInfo's full debug information (a test's
    # object 4.3x smaller, its compile 17% faster).
    list(APPEND sanitize_flags -gline-tables-only)
  endif()
  add_compile_options(${sanitize_flags})
  add_link_options(-fsanitize=address,undefined)
  # Under ASan, Eigen stops trusting glibc's 16-byte malloc alignment and
  # allocates its own way, while the system's libceres (built without ASan)
  # uses malloc as is: matrices made in one and freed in the other corrupt
  # the heap. glibc and ASan both return 16-byte aligned blocks, so restore
  # libceres' assumption.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
# libFuzzer's coverage where the fuzzers look: the libraries (beamcal_add_library)
# and the fuzz targets. The tests and the program need none: it cost a test's
# compile 11%.
set(beamcal_fuzz_coverage $<$<BOOL:${BEAMCAL_FUZZ}>:-fsanitize=fuzzer-no-link>)

include(GNUInstallDirs)

# beamcal_add_library(NAME SOURCES... DEPS ...): one library per folder, exported
# as beamcal::NAME.
function(beamcal_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(beamcal_${name} ${ARG_SOURCES})
  add_library(beamcal::${name} ALIAS beamcal_${name})
  set_target_properties(beamcal_${name} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(beamcal_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/beamcal>)
  target_link_libraries(beamcal_${name} PUBLIC ${ARG_DEPS}
                        PRIVATE $<BUILD_INTERFACE:beamcal_warnings>)
  target_compile_options(beamcal_${name} PRIVATE ${beamcal_fuzz_coverage})
  install(TARGETS beamcal_${name} EXPORT beamcalTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  file(GLOB headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
  install(FILES ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/beamcal/${name})
endfunction()

add_subdirectory(core)
add_subdirectory(export)
add_subdirectory(residuals)
add_subdirectory(estimator)
add_subdirectory(locate)
add_subdirectory(sim)
add_subdirectory(motions)
add_subdirectory(driver)
add_subdirectory(bench)
add_subdirectory(cli)
add_subdirectory(fuzz)

if(BEAMCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Exported CMake package: find_package(beamcal) then link beamcal::estimator.
include(CMakePackageConfigHelpers)
install(EXPORT beamcalTargets NAMESPACE beamcal::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/beamcal)
configure_package_config_file(cmake/beamcalConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/beamcalConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/beamcal)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/beamcalConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/beamcalConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/beamcalConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/beamcal)
