# ciid::sim: stepping of a robot with frictional contact (the physics of ciid-sim), scenes, the
# offline runner; and the ciid-sim executable.
add_library(ciid_sim src/simulator.cpp src/scene.cpp src/contact_adapter.cpp src/offline.cpp src/fault.cpp)
add_library(ciid::sim ALIAS ciid_sim)
target_include_directories(ciid_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ciid_sim PUBLIC ciid::solver yaml-cpp nlohmann_json::nlohmann_json PRIVATE ciid::options)
# "models:" paths in scenes resolve against this folder unless CIID_SHARED_DIR is set at run time.
target_compile_definitions(ciid_sim PRIVATE CIID_SHARED_DIR_DEFAULT="${CIID_SHARED_DIR}")

# Real-time mode and its DDS / CAN faces (the physics library stays free of transport and hw).
add_library(ciid_sim_rt src/realtime.cpp src/dds_frontend.cpp src/can_frontend.cpp)
target_include_directories(ciid_sim_rt PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(ciid_sim_rt PUBLIC ciid::sim ciid::transport ciid::hw PRIVATE ciid::options)

add_executable(ciid-sim src/main.cpp)
target_link_libraries(ciid-sim PRIVATE ciid_sim_rt CLI11::CLI11 ciid::options)
install(TARGETS ciid-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
