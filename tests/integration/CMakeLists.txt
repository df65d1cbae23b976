# Integration: ciidd + ciid-sim (+ `ciid record`) as separate processes, started and stopped by the
# test. Lockstep over DDS (shared memory / 127.0.0.1 only), each test on its own DDS domain.
if(TARGET ciidd AND TARGET ciid-sim AND TARGET ciid AND TARGET ciid::sim)
  ciid_add_test(NAME test_integration_lockstep_dds SOURCES lockstep_dds_test.cpp LIBS ciid::daemon ciid::sim
                TIMEOUT 900)
  target_compile_definitions(test_integration_lockstep_dds PRIVATE CIIDD_PATH="$<TARGET_FILE:ciidd>"
                             CIID_SIM_PATH="$<TARGET_FILE:ciid-sim>" CIID_CLI_PATH="$<TARGET_FILE:ciid>")
  add_dependencies(test_integration_lockstep_dds ciidd ciid-sim ciid)
endif()
