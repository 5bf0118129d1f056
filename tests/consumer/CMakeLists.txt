# A project outside beamcal that uses the installed package.
cmake_minimum_required(VERSION 3.16)
project(beamcal_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(beamcal REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE beamcal::estimator)
