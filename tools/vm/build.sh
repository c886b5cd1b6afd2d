#!/usr/bin/env bash
# Build (once) what tools/vm/run.sh boots: a Debian kernel with SocketCAN, and a busybox initramfs.
#
#   tools/vm/build.sh [--force]
#
# Into $ASEHA_VM_DIR (default: build/vm of the repo, gitignored):
#   dl/                the linux-image-<ver>-amd64 .deb (extracted with dpkg-deb, never installed)
#   vmlinux            the kernel as an uncompressed ELF (booted through its PVH entry)
#   initramfs.cpio.gz  busybox-static + the modules the guest loads at boot (virtio-pci, 9p, can,
#                      can-raw, vcan, with their dependencies) + tools/vm/init as /init
#   kernel.version     the kernel release (uname -r in the guest)
# The kernel is Debian's `linux-image-amd64` (bookworm: 6.1.0-NN); its .deb comes from
# `apt-get download`, so the machine's APT sources must reach a Debian mirror.
# Runs again only with --force or when tools/vm/init changed.
set -euo pipefail

die() { echo "tools/vm/build.sh: $*" >&2; exit 1; }

ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
OUT="${ASEHA_VM_DIR:-$ROOT/build/vm}"
INIT="$ROOT/tools/vm/init"
FORCE=0
[ "${1:-}" = "--force" ] && FORCE=1

if [ "$FORCE" = 0 ] && [ -f "$OUT/vmlinux" ] && [ -f "$OUT/initramfs.cpio.gz" ] \
    && [ "$OUT/initramfs.cpio.gz" -nt "$INIT" ] && [ "$OUT/initramfs.cpio.gz" -nt "$0" ]; then
    exit 0
fi

for tool in apt-get apt-cache dpkg-deb depmod modprobe gzip python3; do
    command -v "$tool" >/dev/null 2>&1 \
        || die "\`$tool\` not found (Debian: apt-get install apt dpkg kmod gzip; see tools/install_ci_deps.sh)"
done
BUSYBOX=/bin/busybox
if ! [ -x "$BUSYBOX" ] || ldd "$BUSYBOX" >/dev/null 2>&1; then
    die "a static busybox is needed at /bin/busybox (Debian: apt-get install busybox-static)"
fi

# The kernel package: the one linux-image-amd64 depends on (an exact version, e.g. 6.1.0-58-amd64).
pkg_of_meta() { apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}'; }
PKG="$(pkg_of_meta || true)"
if [ -z "$PKG" ] && [ "$(id -u)" = 0 ]; then
    echo "tools/vm/build.sh: refreshing the package lists (apt-get update)" >&2
    apt-get update -q >/dev/null
    PKG="$(pkg_of_meta || true)"
fi
[ -n "$PKG" ] || die "no Debian kernel package known to APT (run \`apt-get update\` as root, then retry)"
VER="${PKG#linux-image-}"

mkdir -p "$OUT/dl"
DEB="$(ls "$OUT"/dl/"${PKG}"_*.deb 2>/dev/null | head -n 1 || true)"
if [ -z "$DEB" ]; then
    echo "tools/vm/build.sh: downloading $PKG (about 70 MB)" >&2
    # (as root, apt warns that it downloads unsandboxed: dropped; its exit status is kept)
    (cd "$OUT/dl" && apt-get download -qq "$PKG" 2>&1) > "$OUT/dl/apt.log" \
        || { cat "$OUT/dl/apt.log" >&2; die "apt-get download $PKG failed (is a Debian mirror reachable? try \`apt-get update\`)"; }
    grep -v '^W: Download is performed unsandboxed' "$OUT/dl/apt.log" >&2 || true
    DEB="$(ls "$OUT"/dl/"${PKG}"_*.deb 2>/dev/null | head -n 1 || true)"
    [ -n "$DEB" ] || die "apt-get download $PKG left no .deb in $OUT/dl"
fi

rm -rf "$OUT/kernel"
mkdir -p "$OUT/kernel"
# Only the image and the module tree are needed; the rest of the package is skipped.
dpkg-deb --fsys-tarfile "$DEB" | tar -x -C "$OUT/kernel" --wildcards "./boot/vmlinuz-*" "./lib/modules/*"
KDIR="$OUT/kernel/lib/modules/$VER"
[ -d "$KDIR" ] || die "$DEB has no lib/modules/$VER"
depmod -b "$OUT/kernel" "$VER"
# The uncompressed ELF inside the bzImage: QEMU boots it through its PVH entry (CONFIG_PVH), which
# skips the BIOS and the in-guest xz decompression (about 6 s of a TCG boot).
python3 - "$OUT/kernel/boot/vmlinuz-$VER" "$OUT/vmlinux" <<'PY' || die "no xz-compressed ELF found in vmlinuz-$VER"
import lzma, sys
blob = open(sys.argv[1], "rb").read()
i = blob.find(b"\xfd7zXZ\x00")
while i >= 0:
    try:
        elf = lzma.LZMADecompressor().decompress(blob[i:])
    except lzma.LZMAError:
        elf = b""
    if elf[:4] == b"\x7fELF":
        open(sys.argv[2], "wb").write(elf)
        sys.exit(0)
    i = blob.find(b"\xfd7zXZ\x00", i + 1)
sys.exit(1)
PY

# initramfs: busybox, /init, the module closure.
STAGE="$OUT/initramfs"
rm -rf "$STAGE"
mkdir -p "$STAGE"/{bin,dev,proc,sys,newroot,lib/modules/"$VER"}
cp "$BUSYBOX" "$STAGE/bin/busybox"
ln -s busybox "$STAGE/bin/sh"
install -m 0755 "$INIT" "$STAGE/init"
echo "$VER" > "$STAGE/kernel.version"
: > "$STAGE/modules.load"
# Loaded by /init at boot, in dependency order (the host root has no /lib/modules for this kernel,
# so modprobe inside the guest's chroot could not find them).
for mod in virtio_pci 9pnet_virtio 9p can can_raw vcan; do
    modprobe -d "$OUT/kernel" -S "$VER" --show-depends "$mod" | awk '$1 == "insmod" {print $2}' >> "$STAGE/modules.load.abs"
done
sort -u "$STAGE/modules.load.abs" | while read -r ko; do
    rel="${ko#"$KDIR"/}"
    mkdir -p "$STAGE/lib/modules/$VER/$(dirname "$rel")"
    cp "$ko" "$STAGE/lib/modules/$VER/$rel"
done
awk '!seen[$0]++' "$STAGE/modules.load.abs" | sed "s|^$KDIR/||" > "$STAGE/modules.load"
rm -f "$STAGE/modules.load.abs"
(cd "$STAGE" && find . | LC_ALL=C sort | "$BUSYBOX" cpio -o -H newc -R 0:0 2>/dev/null) | gzip -1 > "$OUT/initramfs.cpio.gz.tmp"
mv "$OUT/initramfs.cpio.gz.tmp" "$OUT/initramfs.cpio.gz"
rm -rf "$OUT/kernel" "$STAGE"  # about 500 MB of modules; the .deb in dl/ stays for a rebuild
echo "$VER" > "$OUT/kernel.version"
echo "tools/vm/build.sh: kernel $VER, initramfs $(du -h "$OUT/initramfs.cpio.gz" | cut -f1) in $OUT" >&2
