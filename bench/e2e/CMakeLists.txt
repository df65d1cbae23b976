# bench_e2e: ciidd + ciid-sim in real time, end to end (tests/integration/realtime_pair.hpp).
#   build/bench/e2e/bench_e2e --benchmark_filter=Dds                  (this machine, over DDS)
#   scripts/run-can-tests.sh build/bench/e2e/bench_e2e --benchmark_filter=Vcan   (QEMU guest)
# CIID_E2E_SECONDS sets the run length (default 30 s).
# Uses the integration tests' helpers (tests/integration/realtime_pair.hpp): built with the tests.
if(TARGET ciidd AND TARGET ciid-sim AND TARGET ciid AND TARGET ciid::sim AND TARGET ciid::test_common)
  add_executable(bench_e2e bench_e2e.cpp)
  # The gtest headers come with pair.hpp (the standing height, shared with the lockstep tests);
  # imported targets are per directory, so found again here.
  find_package(GTest REQUIRED)
  target_link_libraries(bench_e2e PRIVATE ciid::daemon ciid::sim ciid::test_common GTest::gtest benchmark::benchmark
                                          ciid::options)
  target_include_directories(bench_e2e PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
  target_compile_definitions(bench_e2e PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CIID_SHARED_DIR="${CIID_SHARED_DIR}"
                             CIIDD_PATH="$<TARGET_FILE:ciidd>" CIID_SIM_PATH="$<TARGET_FILE:ciid-sim>"
                             CIID_CLI_PATH="$<TARGET_FILE:ciid>")
  add_dependencies(bench_e2e ciidd ciid-sim ciid)
endif()
