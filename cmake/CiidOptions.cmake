# Shared compile settings for every ciid target: link ciid::options.
add_library(ciid_options INTERFACE)
add_library(ciid::options ALIAS ciid_options)
target_compile_options(ciid_options INTERFACE -Wall -Wextra -Wpedantic -Werror -Wshadow
                                              -Wnon-virtual-dtor -Wold-style-cast)
if(CIID_EIGEN_MALLOC_CHECK)
  # Lets tests wrap RT code in Eigen::internal::set_is_malloc_allowed(false).
  target_compile_definitions(ciid_options INTERFACE EIGEN_RUNTIME_NO_MALLOC)
endif()
if(CIID_SANITIZE)
  target_compile_options(ciid_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                -fno-sanitize-recover=undefined)
  target_link_options(ciid_options INTERFACE -fsanitize=address,undefined)
  target_compile_definitions(ciid_options INTERFACE CIID_SANITIZE=1)
endif()

# ../shared (upstream models, vcan-vm runner) sits beside the checkout; tests that need it skip
# (models) or fail loudly (CAN) when it is absent.
if(DEFINED ENV{CIID_SHARED_DIR})
  set(CIID_SHARED_DIR_DEFAULT $ENV{CIID_SHARED_DIR})
else()
  get_filename_component(CIID_SHARED_DIR_DEFAULT ${PROJECT_SOURCE_DIR}/../shared ABSOLUTE)
endif()
set(CIID_SHARED_DIR ${CIID_SHARED_DIR_DEFAULT} CACHE PATH "Folder holding models/ and tools/vcan-vm/")

# Adds a GoogleTest executable registered with CTest.
#   ciid_add_test(NAME name SOURCES a.cpp ... LIBS lib ... [LABELS l ...] [ALLOC_COUNTER]
#                 [TIMEOUT s] [RESOURCE_LOCK name])
# ALLOC_COUNTER links the malloc-counting hook (tests/common/alloc_counter). RESOURCE_LOCK
# dds_pid_domain: the test picks its DDS domain from its pid, in a range other such tests share,
# so two of them at once (ctest -j) could meet on one domain and read each other's samples.
function(ciid_add_test)
  cmake_parse_arguments(T "ALLOC_COUNTER" "NAME;TIMEOUT;RESOURCE_LOCK" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} ciid::test_common GTest::gtest GTest::gmock
                                          GTest::gtest_main ciid::options)
  if(T_ALLOC_COUNTER)
    target_link_libraries(${T_NAME} PRIVATE ciid::alloc_counter)
  endif()
  target_compile_definitions(${T_NAME} PRIVATE CIID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                               CIID_SHARED_DIR="${CIID_SHARED_DIR}")
  include(GoogleTest)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  if(T_RESOURCE_LOCK)
    # LABELS last: an empty label list would otherwise shift the pairs that follow it.
    gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${T_TIMEOUT} RESOURCE_LOCK
                         ${T_RESOURCE_LOCK} LABELS "${T_LABELS}")
  else()
    gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
  endif()
endfunction()
