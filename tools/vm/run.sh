#!/usr/bin/env bash
# Run one command inside a small QEMU guest whose kernel has SocketCAN, with vcan0 up.
#
#   tools/vm/run.sh [--] CMD [ARG...]
#
# The guest sees the host's root file system READ-ONLY and this repo READ-WRITE at the same path
# (so .venv, firmware/build and outputs written under the repo come back to the host); CMD runs
# as root with cwd = the repo, after tools/vcan-up.sh. /tmp in the guest is a fresh tmpfs. The exit
# status is CMD's; 125 means the VM itself could not run (the message names the cause).
# Environment: CI and the names listed in ASEHA_VM_ENV are passed to CMD; ASEHA_VM_TIMEOUT (s,
# default 1500) bounds the whole VM; ASEHA_VM_MEM (MiB, default 2048); ASEHA_VM_DIR (kernel cache,
# default build/vm); ASEHA_VM_VERBOSE=1 shows the kernel's boot messages. See docs/vm.md.
set -euo pipefail

VM_FAIL=125
fail() { echo "tools/vm/run.sh: $*" >&2; exit "$VM_FAIL"; }

ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
VMDIR="${ASEHA_VM_DIR:-$ROOT/build/vm}"
[ "${1:-}" = "--" ] && shift
if [ "$#" -eq 0 ]; then
    echo "usage: tools/vm/run.sh [--] CMD [ARG...]   (runs CMD in the SocketCAN guest, cwd = the repo)" >&2
    exit 2
fi

QEMU="$(command -v qemu-system-x86_64 || true)"
[ -n "$QEMU" ] || fail "qemu-system-x86_64 not found: apt-get install qemu-system-x86 (tools/install_ci_deps.sh)"
command -v bash >/dev/null || fail "bash not found"
case "$ROOT" in
    *[[:space:]]*) fail "the repo path '$ROOT' contains white space, which the kernel command line cannot carry" ;;
esac

ASEHA_VM_DIR="$VMDIR" bash "$ROOT/tools/vm/build.sh" \
    || fail "no guest kernel/initramfs in $VMDIR (tools/vm/build.sh failed; see its message above)"

# The job script: environment, cwd, vcan0, the command, quoted for bash.
mkdir -p "$VMDIR/jobs"
TAG="$(date +%s).$$"
JOB_REL="${VMDIR#"$ROOT"/}/jobs/$TAG.sh"
STATUS_REL="${VMDIR#"$ROOT"/}/jobs/$TAG.status"
case "$JOB_REL" in
    /*) fail "ASEHA_VM_DIR ($VMDIR) must be inside the repo ($ROOT): the guest reads the job from there" ;;
esac
JOB="$ROOT/$JOB_REL"
STATUS="$ROOT/$STATUS_REL"
trap 'rm -f "$JOB" "$STATUS"' EXIT
{
    echo "export PATH=$(printf %q "$ROOT/.venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin")"
    echo "export HOME=/tmp LANG=C.UTF-8 ASEHA_IN_VM=1 MPLBACKEND=Agg"
    for name in CI PYTEST_ADDOPTS ${ASEHA_VM_ENV:-}; do
        if [ -n "${!name+x}" ]; then echo "export $name=$(printf %q "${!name}")"; fi
    done
    echo "cd $(printf %q "$ROOT") || exit 125"
    echo "bash tools/vcan-up.sh >/dev/null || exit 125"
    printf '%q ' "$@"
    echo
} > "$JOB"

KVER="$(cat "$VMDIR/kernel.version")"
APPEND="console=ttyS0 panic=-1 mitigations=off aseha.repo=$ROOT aseha.job=$JOB_REL aseha.status=$STATUS_REL"
if [ "${ASEHA_VM_VERBOSE:-0}" = 1 ]; then APPEND="$APPEND loglevel=7"; else APPEND="$APPEND quiet loglevel=1"; fi

# TCG (no KVM: this project's CI hosts have none, or one a stock kernel hangs on); one vCPU, since
# a second one starves QEMU's 9p I/O thread.
set +e
timeout -k 10 "${ASEHA_VM_TIMEOUT:-1500}" "$QEMU" \
    -nodefaults -no-user-config -display none -no-reboot \
    -machine q35 -accel tcg,tb-size=512 -cpu max -smp 1 -m "${ASEHA_VM_MEM:-2048}" \
    -kernel "$VMDIR/vmlinux" -initrd "$VMDIR/initramfs.cpio.gz" -append "$APPEND" \
    -fsdev local,id=hostroot,path=/,security_model=none,readonly=on,multidevs=remap \
    -device virtio-9p-pci,fsdev=hostroot,mount_tag=hostroot \
    -fsdev "local,id=repo,path=$ROOT,security_model=none,multidevs=remap" \
    -device virtio-9p-pci,fsdev=repo,mount_tag=repo \
    -nic none -serial stdio < /dev/null
qrc=$?
set -e
[ "$qrc" -eq 124 ] && fail "the guest did not finish within ASEHA_VM_TIMEOUT=${ASEHA_VM_TIMEOUT:-1500} s (kernel $KVER)"
[ "$qrc" -eq 0 ] || fail "qemu-system-x86_64 exited with status $qrc (kernel $KVER; ASEHA_VM_VERBOSE=1 shows the boot)"
[ -s "$STATUS" ] || fail "the guest reported no exit status (kernel $KVER; ASEHA_VM_VERBOSE=1 shows the boot)"
exit "$(cat "$STATUS")"
