#!/usr/bin/env bash
# Fetches and unpacks what the SocketCAN test VM boots: Debian's kernel
# (linux-image-amd64 -> its versioned image package) and busybox-static.
# Packages come from Debian's archive through apt-get download and are
# unpacked with dpkg-deb -x into CACHE_DIR, so nothing lands in /boot.
# Idempotent: a stamp file keeps the unpacked tree between runs.
#   tests/vm/fetch_vm_inputs.sh CACHE_DIR
# Leaves CACHE_DIR/vmlinuz, CACHE_DIR/busybox and CACHE_DIR/modules/*.ko
# (CAN, vcan, sch_plug; virtio-pci and 9p for the host directories).
set -euo pipefail
cache=${1:?usage: fetch_vm_inputs.sh CACHE_DIR}
mkdir -p "$cache"
cache=$(cd "$cache" && pwd)
stamp="$cache/inputs.stamp"
# Bump when the set of files below changes, so old caches are refreshed.
layout=3
if [[ -f $stamp && $(head -n1 "$stamp") == "layout $layout" && -f $cache/vmlinuz && -x $cache/busybox ]]; then
  exit 0
fi

# The metapackage only depends on the versioned image package that holds the files.
resolve_kernel() {
  apt-cache depends --important linux-image-amd64 2>/dev/null |
    awk '/Depends: linux-image-[0-9]/ {print $2; exit}'
}
kpkg=$(resolve_kernel || true)
if [[ -z $kpkg ]]; then
  echo "fetch_vm_inputs: apt lists are empty, running apt-get update" >&2
  apt-get update -qq
  kpkg=$(resolve_kernel)
fi
[[ -n $kpkg ]] || { echo "fetch_vm_inputs: cannot resolve linux-image-amd64" >&2; exit 1; }

rm -rf "$cache/debs" "$cache/root" "$cache/modules"
mkdir -p "$cache/debs" "$cache/root" "$cache/modules"
# apt-get download writes into the current directory; _apt cannot always
# write there, which apt reports as a harmless warning.
(cd "$cache/debs" && apt-get download -q "$kpkg" busybox-static 2>&1 | grep -v '^W: Download is performed unsandboxed' >&2 || true)
for deb in "$cache"/debs/*.deb; do
  dpkg-deb -x "$deb" "$cache/root"
done
kver=${kpkg#linux-image-}
vmlinuz="$cache/root/boot/vmlinuz-$kver"
[[ -f $vmlinuz ]] || { echo "fetch_vm_inputs: $vmlinuz missing after unpacking $kpkg" >&2; exit 1; }
cp "$vmlinuz" "$cache/vmlinuz"
cp "$cache/root/bin/busybox" "$cache/busybox"
# The CAN modules are plain modules of this kernel; copy them out
# (decompressing if a later kernel ships them as .ko.xz). sch_plug is the
# queueing discipline that holds frames back, so a test can fill the
# transmit queue of a vcan (which otherwise never queues).
kmod="$cache/root/lib/modules/$kver/kernel"
# The virtio and 9p modules mount the host's /usr and the project's tree
# read-only in the VM (run_vm_tests.sh), so tests can run the real programs
# with all their shared libraries and Python.
for rel in net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan net/sched/sch_plug \
    drivers/virtio/virtio_ring drivers/virtio/virtio drivers/virtio/virtio_pci_modern_dev \
    drivers/virtio/virtio_pci_legacy_dev drivers/virtio/virtio_pci fs/netfs/netfs fs/fscache/fscache \
    net/9p/9pnet net/9p/9pnet_virtio fs/9p/9p; do
  name=$(basename "$rel")
  if [[ -f $kmod/$rel.ko ]]; then
    cp "$kmod/$rel.ko" "$cache/modules/$name.ko"
  elif [[ -f $kmod/$rel.ko.xz ]]; then
    xz -dc "$kmod/$rel.ko.xz" >"$cache/modules/$name.ko"
  elif [[ -f $kmod/$rel.ko.zst ]]; then
    zstd -qdc "$kmod/$rel.ko.zst" >"$cache/modules/$name.ko"
  else
    echo "fetch_vm_inputs: module $rel missing from $kpkg" >&2
    exit 1
  fi
done
# Record each module's dependencies (modinfo's depends= field) so the init
# script can load them in order and a new kernel with new dependencies fails loudly.
for m in "$cache"/modules/*.ko; do
  printf '%s: %s\n' "$(basename "$m" .ko)" "$(strings "$m" | sed -n 's/^depends=//p' | head -n1)"
done >"$cache/modules/deps.txt"
# The unpacked kernel tree is 400 MB; keep only what the VM needs.
rm -rf "$cache/root" "$cache/debs"
printf 'layout %s\n%s\n' "$layout" "$kpkg" >"$stamp"
