# The `ciid` command-line client. Each subcommand lives in its own cmd_*.cpp and registers itself
# (see command_registry.hpp); sources are compiled straight into the executable so registrars stay.
file(GLOB CIID_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(ciid ${CIID_CLI_SOURCES})
target_include_directories(ciid PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
set(CIID_CLI_LIBS ciid::solver CLI11::CLI11 nlohmann_json::nlohmann_json)
foreach(lib ciid::transport ciid::hw ciid::scenario)
  if(TARGET ${lib})
    list(APPEND CIID_CLI_LIBS ${lib})
  endif()
endforeach()
target_link_libraries(ciid PRIVATE ${CIID_CLI_LIBS} ciid::options)
target_compile_definitions(ciid PRIVATE CIID_VERSION="${PROJECT_VERSION}"
                                    CIID_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}")
install(TARGETS ciid RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
