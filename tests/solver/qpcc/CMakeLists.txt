ciid_add_test(NAME test_qpcc_projection SOURCES projection_test.cpp LIBS ciid::solver)
ciid_add_test(NAME test_qpcc_global SOURCES global_test.cpp LIBS ciid::solver)
ciid_add_test(NAME test_qpcc_solver SOURCES solver_test.cpp LIBS ciid::solver ALLOC_COUNTER)
ciid_add_test(NAME test_qpcc_time_limit SOURCES time_limit_test.cpp LIBS ciid::solver ALLOC_COUNTER)
# Problems the controller wrote (data/), solved at the scenario's tolerance.
ciid_add_test(NAME test_qpcc_go2_pushed SOURCES go2_pushed_test.cpp LIBS ciid::solver)
# The problem files (qpcc/problem_json.hpp): round trips, replay, meta.
ciid_add_test(NAME test_qpcc_problem_json SOURCES problem_json_test.cpp LIBS ciid::solver)

# `ciid solve` end to end (runs the built client).
if(TARGET ciid)
  ciid_add_test(NAME test_qpcc_cli SOURCES cli_solve_test.cpp LIBS nlohmann_json::nlohmann_json Eigen3::Eigen)
  add_dependencies(test_qpcc_cli ciid)
  target_compile_definitions(test_qpcc_cli PRIVATE CIID_CLI_PATH="$<TARGET_FILE:ciid>")
endif()

# The polish's internals (solver/src/qpcc/polish.hpp): the analytic angle Hessian.
ciid_add_test(NAME test_qpcc_polish SOURCES polish_test.cpp LIBS ciid::solver ALLOC_COUNTER)
target_include_directories(test_qpcc_polish PRIVATE ${PROJECT_SOURCE_DIR}/solver/src/qpcc)
