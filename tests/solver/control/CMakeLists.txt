ciid_add_test(NAME test_controller SOURCES controller_test.cpp LIBS ciid::solver ALLOC_COUNTER)
ciid_add_test(NAME test_controller_measured_state SOURCES measured_state_test.cpp LIBS ciid::solver ALLOC_COUNTER)
ciid_add_test(NAME test_controller_gap_stabilization SOURCES gap_stabilization_test.cpp LIBS ciid::solver ALLOC_COUNTER)
ciid_add_test(NAME test_controller_contact_velocity SOURCES contact_velocity_test.cpp LIBS ciid::solver ALLOC_COUNTER)
