#!/usr/bin/env bash
# Installs, idempotently, what the throw-away SocketCAN VM needs, and prints
# the path of the kernel image to boot as its last line.
#
#  - Debian packages: qemu-system-x86 and udev (virtme-ng's needs), kmod
#    (depmod/modprobe, for the unpacked kernel's modules), busybox-static
#    (virtme-ng builds its initramfs with it);
#  - PyPI virtme-ng (pinned in hil_tests/requirements.txt) into the project
#    venv (.venv, or $AEA_VENV), with the rest of the Python test deps;
#  - Debian's stock kernel, `apt-get download linux-image-<version>-amd64`,
#    unpacked with `dpkg -x` into the cache dir ($AEA_VM_CACHE, default
#    ~/.cache/aea-hil/vm). It is never installed. $AEA_VM_KERNEL_PKG picks
#    another package than the one linux-image-amd64 depends on.
set -euo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
CACHE=${AEA_VM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/aea-hil/vm}
VENV=${AEA_VENV:-$REPO/.venv}

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO=sudo; fi

log() { echo "vm-setup: $*" >&2; }

apt_updated=0
apt_update() {
    if [ "$apt_updated" = 0 ]; then
        log "apt-get update"
        $SUDO apt-get update -q >&2
        apt_updated=1
    fi
}

need=()
command -v qemu-system-x86_64 >/dev/null || need+=(qemu-system-x86)
command -v udevadm >/dev/null || [ -x /usr/bin/udevadm ] || need+=(udev)
command -v depmod >/dev/null || [ -x /usr/sbin/depmod ] || need+=(kmod)
command -v busybox >/dev/null || need+=(busybox-static)
if [ "${#need[@]}" -gt 0 ]; then
    apt_update
    log "apt-get install ${need[*]}"
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${need[@]}" >&2
fi

if [ ! -x "$VENV/bin/python" ]; then
    log "python3 -m venv $VENV"
    python3 -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import virtme_ng, can, pytest, pytest_timeout' 2>/dev/null; then
    log "pip install -r hil_tests/requirements.txt"
    "$VENV/bin/pip" install -q -r "$REPO/hil_tests/requirements.txt" >&2
fi

PKG=${AEA_VM_KERNEL_PKG:-}
kernel_pkg() { apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}'; }
if [ -z "$PKG" ]; then
    PKG=$(kernel_pkg)
    if [ -z "$PKG" ]; then
        apt_update
        PKG=$(kernel_pkg)
    fi
fi
if [ -z "$PKG" ]; then
    log "cannot resolve the kernel package of linux-image-amd64 (no apt lists?)"
    exit 1
fi

DIR=$CACHE/$PKG
KIMG=$(ls "$DIR"/root/boot/vmlinuz-* 2>/dev/null | head -n 1 || true)
if [ -z "$KIMG" ]; then
    mkdir -p "$DIR"
    rm -rf "$DIR/root.partial" "$DIR"/*.deb
    log "apt-get download $PKG (into $DIR)"
    # apt's _apt sandbox user may not write into $DIR: download in a temp dir it can.
    TMPD=$(mktemp -d)
    chmod 777 "$TMPD"
    if ! (cd "$TMPD" && apt-get download "$PKG" >&2); then
        apt_update
        (cd "$TMPD" && apt-get download "$PKG" >&2)
    fi
    mv "$TMPD"/*.deb "$DIR/"
    rmdir "$TMPD"
    log "dpkg -x (unpacked, not installed)"
    dpkg -x "$DIR"/*.deb "$DIR/root.partial"
    mv "$DIR/root.partial" "$DIR/root"
    rm -f "$DIR"/*.deb
    KIMG=$(ls "$DIR"/root/boot/vmlinuz-* | head -n 1)
fi
if ! ls "$DIR"/root/lib/modules/*/kernel/drivers/net/can/vcan.ko* >/dev/null 2>&1; then
    log "$PKG has no vcan.ko"
    exit 1
fi
echo "$KIMG"
