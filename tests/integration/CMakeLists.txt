# Integration: ciidd + ciid-sim (+ `ciid record`) as separate processes, started and stopped by the
# test. Lockstep over DDS (shared memory / 127.0.0.1 only), each test on its own DDS domain; and
# the same with the motors on vcan, run in the QEMU guest through scripts/run-can-tests.sh.
if(TARGET ciidd AND TARGET ciid-sim AND TARGET ciid AND TARGET ciid::sim)
  set(CIID_INTEGRATION_PATHS CIIDD_PATH="$<TARGET_FILE:ciidd>" CIID_SIM_PATH="$<TARGET_FILE:ciid-sim>"
                             CIID_CLI_PATH="$<TARGET_FILE:ciid>")
  ciid_add_test(NAME test_integration_lockstep_dds SOURCES lockstep_dds_test.cpp LIBS ciid::daemon ciid::sim
                TIMEOUT 900 RESOURCE_LOCK dds_pid_domain)
  target_compile_definitions(test_integration_lockstep_dds PRIVATE ${CIID_INTEGRATION_PATHS})
  add_dependencies(test_integration_lockstep_dds ciidd ciid-sim ciid)

  # Real time (wall clock, SCHED_FIFO when allowed) over DDS, 30 s: run alone, it measures the loop.
  add_executable(test_integration_realtime_dds realtime_dds_test.cpp)
  target_link_libraries(test_integration_realtime_dds PRIVATE ciid::daemon ciid::sim ciid::test_common GTest::gtest
                                                              GTest::gtest_main ciid::options)
  target_compile_definitions(test_integration_realtime_dds PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CIID_SHARED_DIR="${CIID_SHARED_DIR}" ${CIID_INTEGRATION_PATHS})
  add_dependencies(test_integration_realtime_dds ciidd ciid-sim ciid)
  # RUN_SERIAL: it measures the loop, so nothing else runs beside it; the lock as for every test
  # that picks its DDS domain from the pid. 30 s of recording plus start-up and shutdown.
  include(GoogleTest)
  gtest_discover_tests(test_integration_realtime_dds DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE
                       RESOURCE_LOCK dds_pid_domain)

  # Every YAML config reader's error for a missing file and a syntax error (one loader).
  ciid_add_test(NAME test_integration_yaml_errors SOURCES yaml_errors_test.cpp LIBS ciid::daemon ciid::sim ciid::scenario)

  # The CAN data path (MIT encoding, reply lag) in one process on the host: no vcan needed.
  ciid_add_test(NAME test_integration_can_path SOURCES can_path_test.cpp LIBS ciid::daemon ciid::sim ciid::scenario TIMEOUT 600)
  target_compile_definitions(test_integration_can_path PRIVATE CIID_CLI_PATH="$<TARGET_FILE:ciid>")
  add_dependencies(test_integration_can_path ciid ciidd ciid-sim)
  # Its CanPathVcan case needs vcan: the link against ciidd + ciid-sim over vcan, one guest boot
  # (0.9 s of sanding over CAN, about a minute in the guest).
  add_test(NAME can_path_vm_fidelity
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-can-tests.sh --shared-dir ${CIID_SHARED_DIR} --timeout 600
                   $<TARGET_FILE:test_integration_can_path> --gtest_filter=CanPathVcan.*
                   --gtest_also_run_disabled_tests)
  set_tests_properties(can_path_vm_fidelity PROPERTIES TIMEOUT 760 RUN_SERIAL TRUE LABELS "can")

  # Needs vcan0..vcan3: one CTest entry through the CAN runner (QEMU guest on this host); by hand
  #   scripts/run-can-tests.sh build/tests/integration/test_integration_lockstep_can
  add_executable(test_integration_lockstep_can lockstep_can_test.cpp)
  target_link_libraries(test_integration_lockstep_can PRIVATE ciid::daemon ciid::sim ciid::test_common GTest::gtest
                                                              GTest::gtest_main ciid::options)
  target_compile_definitions(test_integration_lockstep_can PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CIID_SHARED_DIR="${CIID_SHARED_DIR}" ${CIID_INTEGRATION_PATHS})
  add_dependencies(test_integration_lockstep_can ciidd ciid-sim ciid)
  # 9 min in the guest here (541 s, the host's 2 cores busy with other builds; a Go2 tick costs
  # 30-50 ms there): alone on the CPUs, as the other VM suites.
  add_test(NAME integration_can_vm_suite
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-can-tests.sh --shared-dir ${CIID_SHARED_DIR} --timeout 1100
                   $<TARGET_FILE:test_integration_lockstep_can>)
  set_tests_properties(integration_can_vm_suite PROPERTIES TIMEOUT 1250 RUN_SERIAL TRUE LABELS "can")
endif()
