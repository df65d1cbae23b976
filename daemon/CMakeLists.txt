# ciid::daemon: the testable parts of ciidd (loop runner, state machine, fault detection, command
# filter, configuration, systemd notify); ciidd itself is main.cpp on top.
file(GLOB CIID_DAEMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ciid_daemon ${CIID_DAEMON_SOURCES})
add_library(ciid::daemon ALIAS ciid_daemon)
target_include_directories(ciid_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
find_package(Threads REQUIRED)
target_link_libraries(ciid_daemon PUBLIC ciid::solver yaml-cpp Threads::Threads PRIVATE PkgConfig::SYSTEMD ciid::options)
# I/O modes are compiled in as the libraries they need exist (folders are added in order, so
# transport/ and hw/ are known here).
if(TARGET ciid::transport)
  target_sources(ciid_daemon PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/dds/dds_io.cpp
                                     ${CMAKE_CURRENT_SOURCE_DIR}/src/dds/reliable_trace.cpp)
  target_link_libraries(ciid_daemon PUBLIC ciid::transport)
  target_compile_definitions(ciid_daemon PUBLIC CIID_DAEMON_HAVE_DDS=1)
endif()
if(TARGET ciid::hw)
  target_sources(ciid_daemon PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/can/can_io.cpp)
  target_link_libraries(ciid_daemon PUBLIC ciid::hw)
  target_compile_definitions(ciid_daemon PUBLIC CIID_DAEMON_HAVE_CAN=1)
endif()

add_executable(ciidd main.cpp)
target_link_libraries(ciidd PRIVATE ciid::daemon CLI11::CLI11 ciid::options)
target_compile_definitions(ciidd PRIVATE CIID_VERSION="${PROJECT_VERSION}")

install(TARGETS ciidd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Units, the CAN helper and the system user live in systemd/ (not a library folder).
add_subdirectory(${PROJECT_SOURCE_DIR}/systemd ${CMAKE_BINARY_DIR}/systemd)
