#!/usr/bin/env bash
# Runs tests on a real kernel CAN stack: boots Debian's kernel in QEMU with an
# initramfs holding busybox, iproute2's ip and tc, can-utils, the test executables
# and their shared libraries, and reads the results from the serial console.
#   run_vm_tests.sh --cache DIR --work DIR --manifest FILE
#                   [--bin HOST_PATH]... [--file HOST_PATH:VM_PATH]... [--host-dir DIR]...
#                   [--smp N] [--mem MB]   (default 1 CPU, 512 MB)
# The host's /usr and every --host-dir (the source and build trees) are shared
# read-only over virtio-9p; init.sh mounts them under /host with the usual
# merged-/usr links, so a test can run host programs with all their libraries
# in a chroot there (tests/vm/host_run.sh).
# Manifest lines (host side): NAME HOST_COMMAND [ARGS...]. Each HOST_COMMAND is
# copied to /tdh/bin/ in the VM and the line is rewritten to point there.
# Exit status: 0 when every manifest test passed in the VM, 1 otherwise.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cache="" work="" manifest=""
bins=() files=() host_dirs=(/usr) smp=1 mem=512
while (($#)); do
  case "$1" in
    --cache) cache=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --manifest) manifest=$2; shift 2 ;;
    --bin) bins+=("$2"); shift 2 ;;
    --file) files+=("$2"); shift 2 ;;
    --host-dir) host_dirs+=("$(cd "$2" && pwd)"); shift 2 ;;
    --smp) smp=$2; shift 2 ;;
    --mem) mem=$2; shift 2 ;;
    *) echo "run_vm_tests: unknown argument $1" >&2; exit 2 ;;
  esac
done
[[ -n $cache && -n $work && -f $manifest ]] || { echo "usage: see header of $0" >&2; exit 2; }
mkdir -p "$cache" "$work"
cache=$(cd "$cache" && pwd) work=$(cd "$work" && pwd)

t0=$(date +%s.%N)
command -v qemu-system-x86_64 >/dev/null ||
  { echo "run_vm_tests: qemu-system-x86_64 missing; scripts/install-deps.sh installs qemu-system-x86" >&2; exit 1; }
"$here/fetch_vm_inputs.sh" "$cache"

root="$work/rootfs"
rm -rf "$root"
mkdir -p "$root"/{bin,lib/modules,usr/local/bin,tdh/bin,etc,proc,sys,dev,tmp}
cp "$cache/busybox" "$root/bin/busybox"
cp "$cache"/modules/*.ko "$cache/modules/deps.txt" "$root/lib/modules/"
cp "$here/init.sh" "$root/init"
chmod +x "$root/init"

# Copies a dynamically linked program and every library ldd names, keeping
# the libraries' host paths so the dynamic loader finds them unchanged.
add_program() {
  local src=$1 dest=$2
  cp "$src" "$dest"
  # Debug info is most of a RelWithDebInfo test binary; the VM unpacks the
  # initramfs under emulation, so every megabyte costs boot time.
  strip --strip-debug "$dest" 2>/dev/null || true
  if ldd "$src" >/dev/null 2>&1; then
    ldd "$src" | grep -o '/[^ ]*' | while read -r lib; do
      [[ -e $lib ]] || continue
      mkdir -p "$root$(dirname "$lib")"
      cp -L "$lib" "$root$lib"
    done
  fi
}
for tool in ip tc candump cansend; do
  add_program "$(PATH=/usr/sbin:/sbin:$PATH command -v "$tool")" "$root/usr/local/bin/$tool"
done
for b in "${bins[@]}"; do
  add_program "$b" "$root/tdh/bin/$(basename "$b")"
done
for f in "${files[@]}"; do
  src=${f%%:*} dst=${f#*:}
  mkdir -p "$root$(dirname "$dst")"
  cp -r "$src" "$root$dst"
done
: >"$root/tdh/manifest"
while read -r name cmd args; do
  [[ -z $name || $name == \#* ]] && continue
  add_program "$cmd" "$root/tdh/bin/$(basename "$cmd")"
  echo "$name /tdh/bin/$(basename "$cmd") $args" >>"$root/tdh/manifest"
done <"$manifest"
virtfs=()
: >"$root/tdh/host_dirs"
for i in "${!host_dirs[@]}"; do
  virtfs+=(-virtfs "local,path=${host_dirs[$i]},mount_tag=host$i,security_model=none,readonly=on")
  echo "host$i ${host_dirs[$i]}" >>"$root/tdh/host_dirs"
done
# The dynamic loader's cache and the alternatives links (BLAS/LAPACK resolve
# through /etc/alternatives), so programs in the /host chroot find their
# libraries as on the host.
[[ -f /etc/ld.so.cache ]] && cp /etc/ld.so.cache "$root/tdh/ld.so.cache"
[[ -d /etc/alternatives ]] && cp -a /etc/alternatives "$root/tdh/alternatives"
{
  echo "export TDH_SOURCE_DIR=/tdh/src"
  echo "export TDH_IN_VM=1"
} >"$root/tdh/env"

initrd="$work/initramfs.cpio.gz"
(cd "$root" && find . | "$cache/busybox" cpio -o -H newc 2>/dev/null | gzip -1) >"$initrd"

accel=tcg
if [[ -r /dev/kvm && -w /dev/kvm ]]; then accel=kvm; fi
console="$work/console.log"
t1=$(date +%s.%N)
# -nodefaults drops the emulated VGA and NIC the tests do not need, which
# saves boot time under TCG; the serial port is the only I/O. Speculation
# mitigations only slow an emulated guest that runs nothing untrusted.
set +e
timeout 420 qemu-system-x86_64 -accel "$accel" -m "$mem" -smp "$smp" -nodefaults -no-reboot \
  -display none -serial stdio -monitor none "${virtfs[@]}" \
  -kernel "$cache/vmlinuz" -initrd "$initrd" \
  -append "console=ttyS0 panic=-1 quiet loglevel=3 mitigations=off rdinit=/init" </dev/null | tee "$console"
qemu_rc=${PIPESTATUS[0]}
set -e
t2=$(date +%s.%N)
awk -v a="$accel" -v k="$(( $(stat -c %s "$initrd") / 1024 ))" -v t0="$t0" -v t1="$t1" -v t2="$t2" -v rc="$qemu_rc" \
  'BEGIN { printf "run_vm_tests: accel=%s initramfs=%s KiB prepare=%.1f s vm=%.1f s qemu_rc=%s\n", a, k, t1 - t0, t2 - t1, rc }'

summary=$(tr -d '\r' <"$console" | grep -E '^TDH-VM-SUMMARY: ' | tail -n1 || true)
[[ -n $summary ]] || { echo "run_vm_tests: the VM printed no summary (boot or init failure)" >&2; exit 1; }
expected=$(grep -cvE '^\s*(#|$)' "$manifest" || true)
passed=$(sed -E 's/.* ([0-9]+) passed.*/\1/' <<<"$summary")
failed=$(sed -E 's/.* ([0-9]+) failed.*/\1/' <<<"$summary")
if [[ $failed != 0 || $passed != "$expected" ]]; then
  echo "run_vm_tests: $passed of $expected VM tests passed, $failed failed" >&2
  exit 1
fi
echo "run_vm_tests: all $expected VM tests passed"
