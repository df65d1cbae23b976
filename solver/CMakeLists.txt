# ciid::solver: rigid-body model and dynamics, contacts, tasks, the QPCC solver and the forward
# contact solver. Knows nothing of DDS or CAN. nlohmann_json only for the problem files
# (problem_json.hpp exposes no JSON type).
file(GLOB_RECURSE CIID_SOLVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ciid_solver ${CIID_SOLVER_SOURCES})
add_library(ciid::solver ALIAS ciid_solver)
target_include_directories(ciid_solver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ciid_solver PUBLIC Eigen3::Eigen yaml-cpp fcl
                                  PRIVATE ${urdfdom_LIBRARIES} tinyxml nlohmann_json::nlohmann_json
                                          ciid::options)
target_include_directories(ciid_solver SYSTEM PRIVATE ${urdfdom_INCLUDE_DIRS})
set_target_properties(ciid_solver PROPERTIES POSITION_INDEPENDENT_CODE ON)
