cmake_minimum_required(VERSION 3.25)
project(ciid VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Full DWARF (-g) made a build 4.9 GB, 98% of it debug info copied into every test binary, and
# filled CI's disk; line tables (-g1) keep backtraces and file:line in gdb at a fraction of that.
set(CIID_DEBUG_INFO lines CACHE STRING "Debug info of RelWithDebInfo/Debug builds: lines (-g1) or full (-g)")
set_property(CACHE CIID_DEBUG_INFO PROPERTY STRINGS lines full)
if(CIID_DEBUG_INFO STREQUAL "lines")
  add_compile_options($<$<CONFIG:RelWithDebInfo,Debug>:-g1>)
elseif(NOT CIID_DEBUG_INFO STREQUAL "full")
  message(FATAL_ERROR "CIID_DEBUG_INFO must be lines or full, not '${CIID_DEBUG_INFO}'")
endif()

option(CIID_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CIID_EIGEN_MALLOC_CHECK "Compile Eigen with EIGEN_RUNTIME_NO_MALLOC so RT code can forbid allocation" ON)
option(CIID_BUILD_TESTS "Build the test suite" ON)
option(CIID_BUILD_BENCH "Build the benchmarks" ON)

include(cmake/CiidOptions.cmake)
include(GNUInstallDirs)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(urdfdom REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(fcl REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

# Each library is one target in its own folder; dependencies point one way:
# solver <- transport, hw <- daemon, sim <- scenario <- cli. Folders are added as they appear.
foreach(dir solver idl transport hw daemon sim scenario cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

if(CIID_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CIID_BUILD_BENCH)
  add_subdirectory(bench)
endif()

install(DIRECTORY configs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/ciid)
