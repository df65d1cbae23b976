#!/usr/bin/env bash
# Runs SocketCAN test (or benchmark) binaries where the interfaces vcan0..vcan3 exist:
#   1. directly, if they exist here (or can be created: root and a kernel with the vcan module);
#   2. otherwise inside the QEMU guest of $CIID_SHARED_DIR/tools/vcan-vm (one boot for everything);
#   3. otherwise it FAILS with an explanation. It never passes without having run the tests.
# Usage: run-can-tests.sh [--shared-dir DIR] [--timeout S] BINARY [ARGS...] [--and BINARY [ARGS...]]...
#   --timeout S: limit for everything run in the guest (default 800 s; the guest-side timeout).
# CTest runs it as the *_can_vm_* entries; by hand, e.g.:
#   scripts/run-can-tests.sh build/tests/hw/test_hw_vcan --gtest_filter='*Silenced*'
#   scripts/run-can-tests.sh build/bench/hw/bench_hw --benchmark_filter=Vcan
set -euo pipefail
nvcan=4
self=$(realpath "$0")
shared=${CIID_SHARED_DIR:-$(cd "$(dirname "$self")/../.." && pwd)/shared}
inside=0
timeout_s=800
while [ $# -gt 0 ]; do
  case $1 in
    --shared-dir) shared=$2; shift 2 ;;
    --timeout) timeout_s=$2; shift 2 ;;
    --inside) inside=1; shift ;;   # set by this script when it re-runs itself in the guest
    *) break ;;
  esac
done
[ $# -gt 0 ] || { echo "usage: $0 [--shared-dir DIR] [--timeout S] BINARY [ARGS...] [--and BINARY [ARGS...]]..." >&2; exit 2; }
[[ $timeout_s =~ ^[0-9]+$ ]] || { echo "run-can-tests: --timeout wants whole seconds (got '$timeout_s')" >&2; exit 2; }

fail() {
  echo "run-can-tests: FAIL: $*" >&2
  echo "run-can-tests: the CAN tests did NOT run. See docs/can.md (CAN tests)." >&2
  exit 1
}

have_vcan() {
  local i
  for ((i = 0; i < nvcan; i++)); do [ -e "/sys/class/net/vcan$i" ] || return 1; done
}

create_vcan() {
  [ "$(id -u)" -eq 0 ] && command -v ip >/dev/null || return 1
  local i
  for ((i = 0; i < nvcan; i++)); do
    [ -e "/sys/class/net/vcan$i" ] && continue
    ip link add dev "vcan$i" type vcan 2>/dev/null || return 1
    ip link set up "vcan$i" || return 1
  done
}

run_all() {
  local rc=0 cmd=()
  for arg in "$@" --and; do
    if [ "$arg" = --and ]; then
      if [ ${#cmd[@]} -gt 0 ]; then
        echo "run-can-tests: running ${cmd[*]} ($(uname -n), $(uname -r))"
        local st=0
        "${cmd[@]}" || st=$?
        if [ $st -ne 0 ]; then
          echo "run-can-tests: ${cmd[0]} failed with status $st" >&2
          rc=$st
        fi
      fi
      cmd=()
    else
      cmd+=("$arg")
    fi
  done
  return $rc
}


if have_vcan || { [ $inside -eq 0 ] && create_vcan; }; then
  run_all "$@"
  exit $?
fi
[ $inside -eq 0 ] || fail "inside the vcan-vm guest but vcan0..vcan$((nvcan - 1)) are missing"

# The shared runner is the reference; scripts/vcan-vm/ carries a copy so a checkout without
# ../shared (a clean CI clone elsewhere) still runs the CAN tests.
runner=$shared/tools/vcan-vm/run-in-vcan-vm.sh
[ -x "$runner" ] || runner=$(cd "$(dirname "$self")" && pwd)/vcan-vm/run-in-vcan-vm.sh
[ -x "$runner" ] || fail "no vcan interfaces here (kernel without SocketCAN/vcan, or not root) and no QEMU runner at $shared/tools/vcan-vm or $runner"
command -v qemu-system-x86_64 >/dev/null || fail "no vcan here and qemu-system-x86_64 is not installed (scripts/install-deps.sh installs qemu-system-x86 and busybox-static)"
echo "run-can-tests: no vcan on this kernel; booting the vcan-vm guest ($runner)"
set +e
"$runner" -n "$nvcan" -t "$timeout_s" -- "$self" --inside --shared-dir "$shared" "$@"
rc=$?
set -e
case $rc in
  0) ;;
  125) fail "the vcan-vm guest did not start (status 125; console tail above)" ;;
  124) fail "the CAN tests timed out in the guest (status 124, after --timeout $timeout_s s)" ;;
  *) echo "run-can-tests: CAN tests failed (status $rc)" >&2 ;;
esac
exit $rc
