#!/usr/bin/env bash
# The SocketCAN checks on a kernel that has vcan: inside the throw-away VM
# (run-vm-tests.sh boots it), or directly on a host whose kernel has vcan.
#
# usage: guest-tests.sh CONFORMANCE_TEST_BIN CAN_ECHO_BIN
#   - modprobe vcan; ip link add dev vcan0 type vcan; ip link set up vcan0
#   - the backend conformance suite on socketcan:vcan0 (prebuilt test binary)
#   - python-can interface="socketcan" exchanging with our backend (can_echo)
# Prints AEA_VM_RESULT=0 on success; exits non-zero on any failure.
set -uo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
VENV=${AEA_VENV:-$REPO/.venv}
CONF_BIN=$1
ECHO_BIN=$2
IFACE=${AEA_CAN_SOCKETCAN:-vcan0}
fail=0

echo
echo "guest: kernel $(uname -r)"
modprobe vcan 2>/dev/null || true # may be built in
if ! ip link show "$IFACE" >/dev/null 2>&1; then
    if ! ip link add dev "$IFACE" type vcan; then
        echo "guest: cannot create $IFACE (no vcan in this kernel)"
        echo "AEA_VM_RESULT=1"
        exit 1
    fi
fi
ip link set up "$IFACE"
ip -d link show "$IFACE" | head -n 3

export AEA_CAN_SOCKETCAN=$IFACE
echo "guest: conformance suite on socketcan:$IFACE"
out=$("$CONF_BIN" --test-threads=1 socketcan_kernel:: 2>&1)
rc=$?
echo "$out"
if [ $rc -ne 0 ] || ! grep -q "test result: ok. [1-9][0-9]* passed" <<<"$out"; then
    echo "guest: conformance suite FAILED (rc $rc)"
    fail=1
fi

echo "guest: python-can socketcan <-> our SocketCAN backend"
out=$(cd "$REPO/hil_tests" && PYTHONDONTWRITEBYTECODE=1 CAN_ECHO_BIN="$ECHO_BIN" \
    "$VENV/bin/python" -m pytest -q -p no:cacheprovider -rs test_hub_socketcan.py 2>&1)
rc=$?
echo "$out"
if [ $rc -ne 0 ] || ! grep -q "1 passed" <<<"$out" || grep -q "skipped" <<<"$out"; then
    echo "guest: python-can exchange FAILED (rc $rc)"
    fail=1
fi

echo "AEA_VM_RESULT=$fail"
exit $fail
