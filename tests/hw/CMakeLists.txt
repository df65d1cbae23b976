# Host tests: protocol packing, load arithmetic, configs, the emulated driver without sockets.
ciid_add_test(NAME test_hw_mit_protocol SOURCES mit_protocol_test.cpp LIBS ciid::hw)
ciid_add_test(NAME test_hw_config SOURCES config_test.cpp LIBS ciid::hw)
ciid_add_test(NAME test_hw_emulated_motor SOURCES emulated_motor_test.cpp LIBS ciid::hw ALLOC_COUNTER)
ciid_add_test(NAME test_hw_can_bus SOURCES can_bus_test.cpp LIBS ciid::hw)
# The bus scheduler's fault latches over socketpairs (make_motor_system_for_testing).
ciid_add_test(NAME test_hw_mit_can_system SOURCES mit_can_system_test.cpp LIBS ciid::hw ALLOC_COUNTER)

# SocketCAN integration tests. They need vcan0..vcan3, which this kind of host lacks, so the binary
# is not registered test by test: the single CTest entry can_vm_suite runs it through
# scripts/run-can-tests.sh, directly where vcan exists, else inside the QEMU guest of
# ${CIID_SHARED_DIR}/tools/vcan-vm, and fails loudly when neither is possible.
add_executable(test_hw_vcan vcan_integration_test.cpp)
target_link_libraries(test_hw_vcan PRIVATE ciid::hw ciid::test_common ciid::alloc_counter GTest::gtest
                                           GTest::gmock GTest::gtest_main ciid::options)
target_compile_definitions(test_hw_vcan PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                CIID_SHARED_DIR="${CIID_SHARED_DIR}")
add_test(NAME can_vm_suite
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-can-tests.sh --shared-dir ${CIID_SHARED_DIR}
                 $<TARGET_FILE:test_hw_vcan>)
# Alone on the CPUs: the guest's timing is what the tolerances were chosen for.
set_tests_properties(can_vm_suite PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE LABELS "can")
