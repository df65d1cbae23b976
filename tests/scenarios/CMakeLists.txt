# Closed-loop scenarios (controller + simulator in lockstep, in process): each metric within its
# bound, a --set variation of each, determinism across two runs. One binary per robot so each stays
# well under a minute on 2 cores.
ciid_add_test(NAME test_scenario_load SOURCES load_test.cpp LIBS ciid::scenario)
ciid_add_test(NAME test_scenario_sanding SOURCES sanding_test.cpp LIBS ciid::scenario TIMEOUT 300)
ciid_add_test(NAME test_scenario_jumping SOURCES jumping_test.cpp LIBS ciid::scenario TIMEOUT 300)
# The command end to end: exit 0 and its files on a passing run, 1 when a bound is missed.
add_test(NAME ciid_scenario_cli_passes
         COMMAND ciid scenario panda_free_space --in-process --duration 1 --no-plot --quiet
                 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_free_space)
add_test(NAME ciid_scenario_cli_missed_bound_exits_1
         COMMAND ciid scenario panda_free_space --in-process --duration 1 --no-plot --quiet --set metrics.path_max.max=1e-9
                 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_free_space_miss)
set_tests_properties(ciid_scenario_cli_missed_bound_exits_1 PROPERTIES WILL_FAIL TRUE)
add_test(NAME ciid_scenario_cli_bad_key_exits_2
         COMMAND ciid scenario panda_free_space --in-process --no-plot --set nosuchkey=1 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_bad)
set_tests_properties(ciid_scenario_cli_bad_key_exits_2 PROPERTIES PASS_REGULAR_EXPRESSION "nosuchkey")
ciid_add_test(NAME test_scenario_push SOURCES push_test.cpp LIBS ciid::scenario TIMEOUT 300)
# ciidd + ciid-sim as processes in lockstep (go2_standing_push: constant targets), twice: within
# bounds and the two daemon traces identical except the wall-clock columns. Also the jump with
# --realtime (in process, paced): the lockstep trace except the wall-clock columns.
ciid_add_test(NAME test_scenario_processes SOURCES processes_test.cpp LIBS ciid::scenario TIMEOUT 300 RESOURCE_LOCK dds_pid_domain)
target_compile_definitions(test_scenario_processes PRIVATE CIID_CLI_PATH="$<TARGET_FILE:ciid>")
add_dependencies(test_scenario_processes ciid ciidd ciid-sim)
# The same processes with ciidd's motors on vcan (`ciid scenario NAME --can`): needs vcan0..3, so each
# runs through scripts/run-can-tests.sh (the QEMU guest on this host), alone on the CPUs, and each
# scenario in a guest boot of its own: a second set of Fast DDS processes in one boot aborted on the
# SHM transport's "owner died" mutex (docs/scenarios.md). Measured wall times are in docs/scenarios.md.
add_executable(test_scenario_can scenario_can_test.cpp)
target_link_libraries(test_scenario_can PRIVATE ciid::scenario ciid::test_common GTest::gtest GTest::gtest_main
                                                ciid::options)
target_compile_definitions(test_scenario_can PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           CIID_SHARED_DIR="${CIID_SHARED_DIR}" CIID_CLI_PATH="$<TARGET_FILE:ciid>")
add_dependencies(test_scenario_can ciid ciidd ciid-sim)
# ciid_add_can_scenario(NAME TEST GUEST_TIMEOUT_S): CTest entry scenario_can_vm_NAME, one guest boot
# running the test_scenario_can case TEST (e.g. ScenarioCan.Go2PushOverVcanWithinBounds); CTest's
# own limit is the guest's plus 160 s for the boot and the shutdown. One more scenario over CAN is
# one more line here (and its TEST not DISABLED_ in scenario_can_test.cpp).
function(ciid_add_can_scenario name test guest_timeout)
  add_test(NAME scenario_can_vm_${name}
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-can-tests.sh --shared-dir ${CIID_SHARED_DIR} --timeout ${guest_timeout}
                   $<TARGET_FILE:test_scenario_can> --gtest_filter=${test})
  math(EXPR ctest_timeout "${guest_timeout} + 160")
  set_tests_properties(scenario_can_vm_${name} PROPERTIES TIMEOUT ${ctest_timeout} RUN_SERIAL TRUE LABELS "can")
endfunction()
# go2_standing_push: 97-183 s in the guest here while the other engineers built.
ciid_add_can_scenario(go2_push ScenarioCan.Go2PushOverVcanWithinBounds 600)
# go2_jumping with its stance task: 163 s with the boot here (session 8, host load 4-6).
ciid_add_can_scenario(go2_jump ScenarioCan.Go2JumpOverVcanWithinBounds 600)
# The --set variation over CAN too: jump_height=0.07, 38 s with the boot here.
ciid_add_can_scenario(go2_jump_7cm ScenarioCan.Go2JumpOverVcanWithinBoundsAt7cm 600)
# The sanding, 7.5 s: 67 s in the guest here (session 11, host idle).
ciid_add_can_scenario(franka_sanding ScenarioCan.FrankaSandingOverVcanWithinBounds 900)
