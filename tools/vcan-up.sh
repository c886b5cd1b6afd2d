#!/usr/bin/env bash
# Create and raise a virtual SocketCAN interface (default vcan0); nothing to do if it is up already.
#
#   tools/vcan-up.sh [IFNAME]
#
# Needs root (or CAP_NET_ADMIN) and a kernel with CAN (CONFIG_CAN, CONFIG_CAN_VCAN). On a kernel
# without CAN use tools/vm/run.sh, which boots a small VM with one (make test-vcan does).
set -euo pipefail

IF="${1:-vcan0}"
me="tools/vcan-up.sh"
nocan() {
    echo "$me: this kernel ($(uname -r)) has no $1, so $IF cannot exist here; run the bench in a VM" \
        "that has it: tools/vm/run.sh -- CMD (e.g. make test-vcan; see docs/vm.md)" >&2
    exit 1
}

if [ -e "/sys/class/net/$IF" ]; then
    if [ "$(cat "/sys/class/net/$IF/type")" != 280 ]; then  # ARPHRD_CAN
        echo "$me: $IF exists but is not a CAN interface" >&2
        exit 1
    fi
    if ip link show dev "$IF" | grep -q '<[^>]*\bUP\b'; then
        echo "$me: $IF is up"
        exit 0
    fi
fi

if ! command -v ip >/dev/null 2>&1; then
    echo "$me: \`ip\` not found (Debian: apt-get install iproute2)" >&2
    exit 1
fi
SUDO=()
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
        SUDO=(sudo -n)
    else
        echo "$me: creating $IF needs root: sudo $0 $IF" >&2
        exit 1
    fi
fi

# The module: loaded already, built in, or loadable.
if ! [ -d /sys/module/vcan ] && ! "${SUDO[@]}" modprobe vcan 2>/dev/null; then
    if ! [ -d /sys/module/can ] && ! [ -e /proc/net/can ]; then
        nocan "CAN support (CONFIG_CAN)"
    fi
    nocan "vcan module (CONFIG_CAN_VCAN)"
fi
if ! [ -e "/sys/class/net/$IF" ]; then
    "${SUDO[@]}" ip link add dev "$IF" type vcan
fi
"${SUDO[@]}" ip link set up "$IF"
echo "$me: $IF is up"
