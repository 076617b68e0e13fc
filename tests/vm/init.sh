#!/bin/busybox sh
# /init of the SocketCAN test VM (see run_vm_tests.sh). Loads the CAN
# modules, brings up vcan0, runs every test of /tdh/manifest and prints one
# machine-readable line per test plus a summary on the serial console, then
# powers the VM off. The host decides pass/fail from those lines only.
/bin/busybox mkdir -p /proc /sys /dev /tmp /run /sbin /usr/bin /usr/sbin
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
mount -t tmpfs tmpfs /tmp
export PATH=/tdh/bin:/usr/local/bin:/bin
export HOME=/tmp TMPDIR=/tmp
. /tdh/env

say() { echo "TDH-VM: $*"; }
die() { say "SETUP-FAILED $*"; echo "TDH-VM-SUMMARY: 0 passed, 1 failed"; poweroff -f; }

# Load each module after the modules named in its depends= field
# (recorded by fetch_vm_inputs.sh), so a kernel with new deps fails loudly.
loaded=" "
pending=$(sed 's/:.*//' /lib/modules/deps.txt)
for round in 1 2 3 4 5; do
  for m in $pending; do
    case "$loaded" in *" $m "*) continue ;; esac
    deps=$(sed -n "s/^$m: //p" /lib/modules/deps.txt | tr ',' ' ')
    ready=1
    for d in $deps; do
      case "$loaded" in *" $d "*) ;; *) ready=0 ;; esac
    done
    if [ $ready = 1 ]; then
      insmod /lib/modules/$m.ko || die "insmod $m"
      loaded="$loaded$m "
    fi
  done
done
for m in $pending; do
  case "$loaded" in *" $m "*) ;; *) die "module $m has unmet dependencies" ;; esac
done
say "modules loaded:$loaded"

ip link set lo up
ip link add dev vcan0 type vcan || die "ip link add vcan0"
ip link set up vcan0 || die "ip link set up vcan0"
# A second interface for tests that need a quiet bus of their own.
ip link add dev vcan1 type vcan && ip link set up vcan1

# The host directories shared over 9p (run_vm_tests.sh), read-only, under
# /host with merged-/usr links and fresh /tmp, /dev/shm, /proc, /sys, so
# host_run.sh can chroot there. vcan0/vcan1 are the same in the chroot.
if [ -s /tdh/host_dirs ]; then
  mkdir -p /host/etc /host/tmp /host/proc /host/sys /host/dev /host/run
  # The fresh /tmp first: a project tree that lives under the host's /tmp (a
  # CI clone) is mounted on top of it, not hidden by it.
  mount -t tmpfs tmpfs /host/tmp
  while read -r tag dir; do
    mkdir -p "/host$dir"
    mount -t 9p -o trans=virtio,version=9p2000.L,ro,cache=loose,msize=262144 "$tag" "/host$dir" ||
      die "mount 9p $tag at /host$dir"
  done </tdh/host_dirs
  for l in lib lib64 bin sbin; do [ -e "/host/$l" ] || ln -s "usr/$l" "/host/$l"; done
  [ -f /tdh/ld.so.cache ] && cp /tdh/ld.so.cache /host/etc/ld.so.cache
  [ -d /tdh/alternatives ] && cp -a /tdh/alternatives /host/etc/alternatives
  echo "root:x:0:0:root:/tmp:/bin/sh" >/host/etc/passwd
  echo "root:x:0:" >/host/etc/group
  mount -t proc proc /host/proc
  mount -t sysfs sysfs /host/sys
  mount -t devtmpfs devtmpfs /host/dev
  mkdir -p /host/dev/shm
  mount -t tmpfs tmpfs /host/dev/shm
  export TDH_HOST_ROOT=/host
  say "host directories:$(cut -d' ' -f2 /tdh/host_dirs | tr '\n' ' ')"
fi

passed=0
failed=0
# Manifest lines: NAME COMMAND [ARGS...]; COMMAND is a path inside the VM.
while read -r name cmd args; do
  case "$name" in ''|'#'*) continue ;; esac
  say "RUN $name"
  start=$(cut -d' ' -f1 /proc/uptime)
  # shellcheck disable=SC2086
  timeout "${TDH_VM_TEST_TIMEOUT_S:-240}" "$cmd" $args </dev/null 2>&1
  rc=$?
  end=$(cut -d' ' -f1 /proc/uptime)
  if [ $rc = 0 ]; then
    passed=$((passed + 1)); say "PASS $name ($start..$end s)"
  else
    failed=$((failed + 1)); say "FAIL $name rc=$rc"
  fi
done </tdh/manifest
echo "TDH-VM-SUMMARY: $passed passed, $failed failed"
sync
poweroff -f
