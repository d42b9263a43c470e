cmake_minimum_required(VERSION 3.25)
project(gsh VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GshOptions)

# Where the data-driven suites find ../shared/data (overridable at configure time and by the
# GSH_SHARED_DATA environment variable at run time).
set(GSH_SHARED_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH "shared data folder")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
include(GshPcl)

enable_testing()

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(models)
add_subdirectory(server)
add_subdirectory(client)

# Tests and benchmarks need GoogleTest and Google Benchmark; an image build turns them off.
option(GSH_BUILD_TESTS "Build the tests and benchmarks" ON)
# libFuzzer targets (tests/fuzz): needs clang (Debian's clang-19 for <expected>).
option(GSH_FUZZ "Build the libFuzzer targets" OFF)
if(GSH_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(GSH_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
