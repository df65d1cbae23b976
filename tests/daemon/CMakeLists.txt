# ciid::daemon unit tests: one file per source file, the ciidd process tests are in tests/systemd.
ciid_add_test(NAME test_daemon_histogram SOURCES histogram_test.cpp LIBS ciid::daemon)
ciid_add_test(NAME test_daemon_loop_runner SOURCES loop_runner_test.cpp LIBS ciid::daemon ALLOC_COUNTER)
ciid_add_test(NAME test_daemon_state_machine SOURCES state_machine_test.cpp LIBS ciid::daemon)
ciid_add_test(NAME test_daemon_command_filter SOURCES command_filter_test.cpp LIBS ciid::daemon ALLOC_COUNTER)
ciid_add_test(NAME test_daemon_fault_monitor SOURCES fault_monitor_test.cpp LIBS ciid::daemon ALLOC_COUNTER)
ciid_add_test(NAME test_daemon_config SOURCES config_test.cpp LIBS ciid::daemon)
ciid_add_test(NAME test_daemon_core SOURCES core_test.cpp LIBS ciid::daemon ALLOC_COUNTER)
ciid_add_test(NAME test_daemon_target_queue SOURCES target_queue_test.cpp LIBS ciid::daemon ALLOC_COUNTER)
if(TARGET ciid::transport)
  ciid_add_test(NAME test_daemon_dds_io SOURCES dds_io_test.cpp LIBS ciid::daemon ciid::transport)
  ciid_add_test(NAME test_daemon_reliable_trace SOURCES reliable_trace_test.cpp LIBS ciid::daemon ciid::transport
                ALLOC_COUNTER RESOURCE_LOCK dds_pid_domain)
endif()
if(TARGET ciid::hw)
  # Needs vcan0: registered as one CTest entry through the CAN runner (QEMU guest on this host).
  add_executable(test_daemon_can_vcan can_io_vcan_test.cpp)
  target_link_libraries(test_daemon_can_vcan PRIVATE ciid::daemon ciid::hw ciid::test_common GTest::gtest
                                                     GTest::gtest_main ciid::options)
  target_compile_definitions(test_daemon_can_vcan PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME daemon_can_vm_suite
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-can-tests.sh --shared-dir ${CIID_SHARED_DIR}
                   $<TARGET_FILE:test_daemon_can_vcan>)
  set_tests_properties(daemon_can_vm_suite PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE LABELS "can")
endif()
# controller.type qpcc: the tick closed over the simulator's Go2 in lockstep, and ciidd --check.
if(TARGET ciid::sim)
  ciid_add_test(NAME test_daemon_qpcc_closed_loop SOURCES qpcc_closed_loop_test.cpp LIBS ciid::daemon ciid::sim ALLOC_COUNTER)
endif()
add_test(NAME ciidd_check_accepts_qpcc_config
         COMMAND ciidd --check --config ${PROJECT_SOURCE_DIR}/configs/daemon/go2_qpcc.yaml)
set_tests_properties(ciidd_check_accepts_qpcc_config PROPERTIES PASS_REGULAR_EXPRESSION "configuration OK")
# Exit code 2 and the key named (the regex only matches the error line).
add_test(NAME ciidd_check_names_bad_qpcc_key
         COMMAND ciidd --check --config ${PROJECT_SOURCE_DIR}/configs/daemon/go2_qpcc.yaml --set controller.gain=1)
set_tests_properties(ciidd_check_names_bad_qpcc_key PROPERTIES
                     PASS_REGULAR_EXPRESSION "go2_qpcc.yaml: controller.gain: unknown key")
add_test(NAME ciidd_check_names_bad_not_converged
         COMMAND ciidd --check --config ${PROJECT_SOURCE_DIR}/configs/daemon/go2_qpcc.yaml --set controller.not_converged=skip)
set_tests_properties(ciidd_check_names_bad_not_converged PROPERTIES
                     PASS_REGULAR_EXPRESSION "go2_qpcc.yaml: controller.not_converged: expected use or hold")
add_test(NAME ciidd_check_names_bad_dump_problems
         COMMAND ciidd --check --config ${PROJECT_SOURCE_DIR}/configs/daemon/go2_qpcc.yaml
                 --set controller.dump_problems.max_files=0)
set_tests_properties(ciidd_check_names_bad_dump_problems PROPERTIES
                     PASS_REGULAR_EXPRESSION "go2_qpcc.yaml: controller.dump_problems.max_files: expected 1 to")
# --check creates the folder, or fails naming it (nothing can be created under /proc).
add_test(NAME ciidd_check_names_unwritable_dump_dir
         COMMAND ciidd --check --config ${PROJECT_SOURCE_DIR}/configs/daemon/go2_qpcc.yaml
                 --set controller.dump_problems.dir=/proc/ciid-problems)
set_tests_properties(ciidd_check_names_unwritable_dump_dir PROPERTIES
                     PASS_REGULAR_EXPRESSION "go2_qpcc.yaml: controller.dump_problems.dir: cannot create /proc/ciid-problems")
add_test(NAME ciidd_check_names_bad_qpcc_gain
         COMMAND ciidd --check --config ${PROJECT_SOURCE_DIR}/configs/daemon/go2_qpcc.yaml --set controller.kp=-1)
set_tests_properties(ciidd_check_names_bad_qpcc_gain PROPERTIES PASS_REGULAR_EXPRESSION "controller.kp: gains must be")
