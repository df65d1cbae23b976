# ciid::scenario: scenario files (controller config + scene + target script + metric bounds), the
# in-process lockstep harness (controller tick → one simulator step) and the metrics of a trace.
# Depends on the solver (controller) and the simulator library only: no transport, no hw.
add_library(ciid_scenario src/load.cpp src/harness.cpp src/metrics.cpp)
add_library(ciid::scenario ALIAS ciid_scenario)
target_include_directories(ciid_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ciid_scenario PUBLIC ciid::solver ciid::sim yaml-cpp nlohmann_json::nlohmann_json
                                    PRIVATE ciid::options)
