#!/usr/bin/env bash
# Install the Debian packages the firmware targets need (idempotent, non-interactive):
#   gcc-arm-none-eabi, libnewlib-arm-none-eabi  -> make -C firmware m4 / check-nofloat / size
#   cppcheck                                    -> make -C firmware misra
#   gcc, make                                   -> make -C firmware host / test (usually present)
#   valgrind                                    -> callgrind instruction counts (tests/test_fw_build.py)
#   clang-format                                -> make -C firmware format-check (tests/test_fw_build.py)
#   qemu-system-arm                             -> PIL on the Cortex-M4 (tests/test_pil.py)
#   clang, libclang-rt-14-dev                   -> libFuzzer harness (tests/test_fuzz.py); Debian 12's
#                                                  clang 14 finds libclang_rt.fuzzer/asan/ubsan there
#   qemu-system-x86, busybox-static, kmod       -> the SocketCAN VM of make test-vcan (tools/vm/)
#   can-utils, iproute2                         -> candump/cansend/canplayer/log2asc, ip (tests/test_vcan.py)
# Packages already installed are left alone; apt-get runs only when something is missing.
set -euo pipefail

PACKAGES=(gcc make gcc-arm-none-eabi libnewlib-arm-none-eabi cppcheck valgrind clang-format
          qemu-system-arm clang libclang-rt-14-dev qemu-system-x86 busybox-static kmod can-utils iproute2)

missing=()
for pkg in "${PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done

if [ "${#missing[@]}" -eq 0 ]; then
    echo "install_ci_deps: all present (${PACKAGES[*]})"
    exit 0
fi

if ! command -v apt-get >/dev/null 2>&1; then
    echo "install_ci_deps: apt-get not found; install manually: ${missing[*]}" >&2
    exit 1
fi

SUDO=()
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        SUDO=(sudo -n)
    else
        echo "install_ci_deps: not root and no sudo; install manually: ${missing[*]}" >&2
        exit 1
    fi
fi

export DEBIAN_FRONTEND=noninteractive
echo "install_ci_deps: installing ${missing[*]}"
# Try without refreshing the package lists first; refresh once if that fails.
if ! "${SUDO[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"; then
    "${SUDO[@]}" apt-get update -q
    "${SUDO[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

for tool in arm-none-eabi-gcc arm-none-eabi-nm arm-none-eabi-size cppcheck make valgrind clang-format \
        qemu-system-arm clang qemu-system-x86_64 busybox depmod candump ip; do
    command -v "$tool" >/dev/null 2>&1 || { echo "install_ci_deps: $tool still missing" >&2; exit 1; }
done
echo "install_ci_deps: done"
