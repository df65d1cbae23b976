# Transport tests. Each ctest process picks its own DDS domain and topic namespace from its pid
# (peer_process.hpp), so tests running concurrently never see each other.
add_executable(transport_peer peer.cpp)
target_link_libraries(transport_peer PRIVATE ciid::transport ciid::options)

ciid_add_test(NAME test_transport_handoff SOURCES handoff_test.cpp LIBS ciid::transport ALLOC_COUNTER)
ciid_add_test(NAME test_transport_validate SOURCES validate_test.cpp LIBS ciid::transport)
ciid_add_test(NAME test_transport_types SOURCES types_test.cpp LIBS ciid::transport)
ciid_add_test(NAME test_transport_endpoints SOURCES endpoints_test.cpp LIBS ciid::transport ALLOC_COUNTER
              TIMEOUT 120 RESOURCE_LOCK dds_pid_domain)
ciid_add_test(NAME test_transport_listener_exceptions SOURCES listener_exceptions_test.cpp LIBS ciid::transport
              TIMEOUT 120 RESOURCE_LOCK dds_pid_domain)
ciid_add_test(NAME test_transport_loopback SOURCES loopback_test.cpp LIBS ciid::transport TIMEOUT 120 RESOURCE_LOCK dds_pid_domain)
target_compile_definitions(test_transport_loopback PRIVATE TRANSPORT_PEER="$<TARGET_FILE:transport_peer>")
add_dependencies(test_transport_loopback transport_peer)

if(TARGET ciid)
  ciid_add_test(NAME test_transport_cli SOURCES cli_test.cpp LIBS ciid::transport nlohmann_json::nlohmann_json
                TIMEOUT 120 RESOURCE_LOCK dds_pid_domain)
  target_compile_definitions(test_transport_cli PRIVATE CIID_CLI="$<TARGET_FILE:ciid>")
  add_dependencies(test_transport_cli ciid)
endif()
