add_executable(bench_daemon bench_daemon.cpp)
target_link_libraries(bench_daemon PRIVATE ciid::daemon benchmark::benchmark ciid::options)

# bench_wakeup: the machine's floor for a 1 kHz loop (bare clock_nanosleep, SCHED_FIFO, mlockall;
# a cyclictest equivalent). `bench_wakeup --seconds 60 --cpu 1` (or --cpu -1: not pinned).
add_executable(bench_wakeup bench_wakeup.cpp)
target_link_libraries(bench_wakeup PRIVATE ciid::daemon ciid::options)
