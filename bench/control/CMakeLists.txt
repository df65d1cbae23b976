add_executable(bench_control bench_control.cpp)
target_link_libraries(bench_control PRIVATE ciid::solver benchmark::benchmark ciid::options)
target_compile_definitions(bench_control PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The Go2 standing height of the tests (tests/common/go2_standing.hpp).
target_include_directories(bench_control PRIVATE ${PROJECT_SOURCE_DIR}/tests/common)
