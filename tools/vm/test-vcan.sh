#!/usr/bin/env bash
# `make test-vcan`: the vcan-marked tests (tests/test_vcan.py, tests/test_linux_ecu.py) on a real
# SocketCAN vcan0.
#   - this host has vcan0 (tools/vcan-up.sh made it): run them here;
#   - otherwise: run them inside the VM of tools/vm/run.sh (a kernel with CAN, vcan0 up).
# If the VM cannot run (no qemu, no kernel): under CI=true that fails; elsewhere it is a skip,
# with the reason, and exit status 0. ASEHA_VCAN_VM=1 forces the VM even when vcan0 exists here.
set -euo pipefail
cd "$(dirname "$0")/../.."
COLOR=no
[ -t 1 ] && COLOR=yes
# --durations: each test's time in the guest (setup = the shared bench run), for docs/vm.md.
PYTEST=(.venv/bin/pytest -q -m vcan --color="$COLOR" --durations=0 --durations-min=0.5 tests/test_vcan.py tests/test_linux_ecu.py)

if [ -e /sys/class/net/vcan0 ] && [ "${ASEHA_VCAN_VM:-0}" != 1 ]; then
    exec "${PYTEST[@]}" "$@"
fi

# The SIL firmware library and the C virtual ECU are built on the host (a compiler in the TCG
# guest is very slow).
make -s -C firmware host linux linux-san >/dev/null

set +e
t0=$(date +%s)
bash tools/vm/run.sh -- "${PYTEST[@]}" "$@"
rc=$?
set -e
if [ "$rc" -ne 125 ]; then
    echo "test-vcan: VM run took $(( $(date +%s) - t0 )) s wall (boot included), exit status $rc"
else
    if [ "${CI:-}" = true ]; then
        echo "test-vcan: FAILED: the VM could not run (see above); CI=true requires it" >&2
        exit 1
    fi
    echo "test-vcan: SKIPPED: the VM could not run (see above) and this host has no vcan0" >&2
    exit 0
fi
exit "$rc"
