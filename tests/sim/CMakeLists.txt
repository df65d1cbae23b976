ciid_add_test(NAME test_sim_physics SOURCES physics_test.cpp LIBS ciid::sim ALLOC_COUNTER)
ciid_add_test(NAME test_sim_scene SOURCES scene_test.cpp LIBS ciid::sim)
ciid_add_test(NAME test_sim_fault SOURCES fault_test.cpp LIBS ciid::sim ALLOC_COUNTER)
# The executable end to end: exit code and JSON summary.
add_test(NAME ciid_sim_offline_ball_drop
         COMMAND ciid-sim --offline --config ${PROJECT_SOURCE_DIR}/configs/scenes/ball_drop.yaml --duration 0.2 --json)
set_tests_properties(ciid_sim_offline_ball_drop PROPERTIES PASS_REGULAR_EXPRESSION "\"energy_end\"")
add_test(NAME ciid_sim_rejects_bad_override
         COMMAND ciid-sim --offline --config ${PROJECT_SOURCE_DIR}/configs/scenes/block_on_slope.yaml --set sim.nope.x=1)
set_tests_properties(ciid_sim_rejects_bad_override PROPERTIES WILL_FAIL TRUE)
# Faults from the command line: a bad entry is refused with the file and the key (exit code 2).
add_test(NAME ciid_sim_rejects_bad_fault_override
         COMMAND ciid-sim --offline --config ${PROJECT_SOURCE_DIR}/configs/scenes/ball_drop.yaml
                 "--set=faults=[{type: push, target: ball, force: [1, 0, 0]}]")
set_tests_properties(ciid_sim_rejects_bad_fault_override PROPERTIES
                     PASS_REGULAR_EXPRESSION "ball_drop.yaml: faults\\[0\\]\\.duration: a push needs a finite duration")
# MuJoCo is a test-only reference (libmujoco-dev).
find_package(mujoco REQUIRED)
ciid_add_test(NAME test_sim_mujoco_crosscheck SOURCES mujoco_crosscheck_test.cpp LIBS ciid::sim mujoco::mujoco)
# Real-time mode facing a DDS peer (in-process and the executable); a few seconds each.
ciid_add_test(NAME test_sim_frontend_dds SOURCES frontend_dds_test.cpp LIBS ciid_sim_rt ALLOC_COUNTER TIMEOUT 120 RESOURCE_LOCK dds_pid_domain)
target_compile_definitions(test_sim_frontend_dds PRIVATE CIID_SIM_EXE="$<TARGET_FILE:ciid-sim>")
add_dependencies(test_sim_frontend_dds ciid-sim)
# The simulator's contacts on the base-state topic too (what ciidd over CAN traces), in process.
ciid_add_test(NAME test_sim_frontend_base_contacts SOURCES frontend_base_contacts_test.cpp LIBS ciid_sim_rt TIMEOUT 120)
# DDS stream faults: a peer subscriber and ciidd's core end to end against the real-time loop.
ciid_add_test(NAME test_sim_fault_dds SOURCES fault_dds_test.cpp LIBS ciid_sim_rt ciid::daemon TIMEOUT 180 RESOURCE_LOCK dds_pid_domain)
# Real-time mode with the motor drivers on vcan, and the CAN fault injection (sim level, against
# ciidd's core end to end, SIGKILL of a commander): need vcan0..3, so they run as the single CTest
# entry sim_can_vm_suite through scripts/run-can-tests.sh (directly where vcan exists, else in the
# QEMU guest of ${CIID_SHARED_DIR}/tools/vcan-vm; it fails loudly when neither is possible).
add_executable(test_sim_frontend_can frontend_can_test.cpp)
target_link_libraries(test_sim_frontend_can PRIVATE ciid_sim_rt ciid::test_common GTest::gtest GTest::gtest_main
                                                    ciid::options)
target_compile_definitions(test_sim_frontend_can PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                         CIID_SHARED_DIR="${CIID_SHARED_DIR}")
add_executable(test_sim_fault_can fault_can_test.cpp)
target_link_libraries(test_sim_fault_can PRIVATE ciid_sim_rt ciid::daemon ciid::hw ciid::test_common ciid::alloc_counter GTest::gtest
                                                 GTest::gtest_main ciid::options)
target_compile_definitions(test_sim_fault_can PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                      CIID_SHARED_DIR="${CIID_SHARED_DIR}")
add_test(NAME sim_can_vm_suite
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-can-tests.sh --shared-dir ${CIID_SHARED_DIR}
                 $<TARGET_FILE:test_sim_frontend_can> --and $<TARGET_FILE:test_sim_fault_can>)
set_tests_properties(sim_can_vm_suite PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE LABELS "can")
