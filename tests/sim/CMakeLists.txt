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
# MuJoCo is a test-only reference (libmujoco-dev).
find_package(mujoco REQUIRED)
ciid_add_test(NAME test_sim_mujoco_crosscheck SOURCES mujoco_crosscheck_test.cpp LIBS ciid::sim mujoco::mujoco)
# Real-time mode facing a DDS peer (in-process and the executable); a few seconds each.
ciid_add_test(NAME test_sim_frontend_dds SOURCES frontend_dds_test.cpp LIBS ciid_sim_rt ALLOC_COUNTER TIMEOUT 120)
target_compile_definitions(test_sim_frontend_dds PRIVATE CIID_SIM_EXE="$<TARGET_FILE:ciid-sim>")
add_dependencies(test_sim_frontend_dds ciid-sim)
# Real-time mode with the motor drivers on vcan: only where vcan0..3 exist. Built but NOT registered
# with CTest yet: in the vcan-vm guest the physics runs well below real time and the PD-hold bound
# fails intermittently. By hand: scripts/run-can-tests.sh build/tests/sim/test_sim_frontend_can
add_executable(test_sim_frontend_can frontend_can_test.cpp)
target_link_libraries(test_sim_frontend_can PRIVATE ciid_sim_rt ciid::test_common GTest::gtest GTest::gtest_main
                                                    ciid::options)
target_compile_definitions(test_sim_frontend_can PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                         CIID_SHARED_DIR="${CIID_SHARED_DIR}")
